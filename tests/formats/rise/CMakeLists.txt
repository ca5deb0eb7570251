histpol_add_test(NAME rise_layout_test SOURCES rise_layout_test.cpp LIBS histpol_rise)
