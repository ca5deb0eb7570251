histpol_add_test(NAME pickle_test SOURCES pickle_test.cpp LIBS histpol_pickle)
