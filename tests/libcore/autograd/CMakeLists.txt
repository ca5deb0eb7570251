histpol_add_test(NAME autograd_test
  SOURCES tensor_test.cpp variable_test.cpp ops_gradcheck_test.cpp ops_forward_test.cpp
    conv_direct_test.cpp conv_nhwc_test.cpp conv_channels_last_test.cpp
  LIBS histpol_autograd TIMEOUT 120)
