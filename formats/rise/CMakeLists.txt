# rise: the RISE / RH20T image layout — calibration dicts, per-frame files, and a writer.
add_library(histpol_rise rise_layout.cpp)
target_link_libraries(histpol_rise PUBLIC histpol_pickle histpol_npy histpol_base Eigen3::Eigen
                      opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
target_include_directories(histpol_rise PUBLIC ${OpenCV_INCLUDE_DIRS})
histpol_cli_library(histpol_rise)
