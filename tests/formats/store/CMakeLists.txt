histpol_add_test(NAME store_test SOURCES store_test.cpp LIBS histpol_store)
