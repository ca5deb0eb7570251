histpol_add_test(NAME base_test
  SOURCES error_test.cpp progress_test.cpp atomic_file_test.cpp
  LIBS histpol_base)
