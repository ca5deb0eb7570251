histpol_add_test(NAME nn_test
  SOURCES module_test.cpp module_gradcheck_test.cpp toy_transformer_test.cpp state_dict_test.cpp
  LIBS histpol_optim TIMEOUT 120)
