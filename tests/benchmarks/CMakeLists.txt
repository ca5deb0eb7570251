# Benchmarks (Google Benchmark programs and timing tools); each subfolder with a CMakeLists.txt
# is one benchmark module. They are built but never run by ctest; see docs/benchmarks.md.
file(GLOB HISTPOL_BENCH_DIRS LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT HISTPOL_BENCH_DIRS)
foreach(dir ${HISTPOL_BENCH_DIRS})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
