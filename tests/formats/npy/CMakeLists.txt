histpol_add_test(NAME npy_test SOURCES npy_test.cpp LIBS histpol_npy)
