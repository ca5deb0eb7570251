# geometry: camera models, back-projection and rigid transforms shared by tracking, datasets and
# deployment.
add_library(histpol_geometry camera.cpp)
target_link_libraries(histpol_geometry PUBLIC histpol_base Eigen3::Eigen opencv_core)
target_include_directories(histpol_geometry PUBLIC ${OpenCV_INCLUDE_DIRS})
histpol_cli_library(histpol_geometry)
