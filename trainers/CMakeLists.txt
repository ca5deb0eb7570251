# trainers: training loops for the track encoder and the policies (added with the policies issue).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/CMakeLists.txt)
  add_subdirectory(src)
endif()
