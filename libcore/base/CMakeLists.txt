# base: the error type, pose conventions, progress reporting and atomic file writing that every module uses.
add_library(histpol_base
  error.cpp
  progress.cpp
  atomic_file.cpp
  pose.cpp
)
target_include_directories(histpol_base PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_base PUBLIC Threads::Threads Eigen3::Eigen)
target_compile_definitions(histpol_base PUBLIC HISTPOL_VERSION="${PROJECT_VERSION}")
