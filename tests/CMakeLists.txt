# tests: GoogleTest suites mirroring the source tree; every folder with a CMakeLists.txt is added.
find_package(GTest REQUIRED)
include(GoogleTest)

# histpol_add_test(NAME name SOURCES a.cpp b.cpp LIBS lib1 lib2 [TIMEOUT seconds])
function(histpol_add_test)
  cmake_parse_arguments(T "" "NAME;TIMEOUT" "SOURCES;LIBS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${T_NAME} PRIVATE
    HISTPOL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    HISTPOL_SHARED_DIR="${HISTPOL_SHARED_DIR}"
    HISTPOL_BINARY_DIR="${CMAKE_BINARY_DIR}")
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  gtest_discover_tests(${T_NAME} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${T_TIMEOUT})
endfunction()

# A regex of test folders to leave out of this build directory (a developer aid while another
# folder is mid-edit in a shared checkout), e.g. -DHISTPOL_TEST_EXCLUDE=libcore/runtime.
set(HISTPOL_TEST_EXCLUDE "" CACHE STRING "Regex of test folders to skip")
file(GLOB_RECURSE HISTPOL_TEST_LISTS CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
list(SORT HISTPOL_TEST_LISTS)
foreach(list_file ${HISTPOL_TEST_LISTS})
  get_filename_component(dir ${list_file} DIRECTORY)
  if(HISTPOL_TEST_EXCLUDE AND dir MATCHES "${HISTPOL_TEST_EXCLUDE}")
    continue()
  endif()
  if(NOT dir MATCHES "/benchmarks")
    add_subdirectory(${dir})
  endif()
endforeach()

if(HISTPOL_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/benchmarks/CMakeLists.txt)
  find_package(benchmark REQUIRED)
  add_subdirectory(benchmarks)
endif()
