# image: PNG structure checks (truncation, CRC) without decoding, and decoding helpers.
add_library(histpol_image png_check.cpp)
target_link_libraries(histpol_image PUBLIC histpol_base opencv_core opencv_imgcodecs ZLIB::ZLIB)
target_include_directories(histpol_image PUBLIC ${OpenCV_INCLUDE_DIRS})
histpol_cli_library(histpol_image)
