histpol_add_test(NAME optim_test SOURCES optim_test.cpp LIBS histpol_optim TIMEOUT 60)
