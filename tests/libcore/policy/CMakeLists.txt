histpol_add_test(NAME policy_test
  SOURCES track_encoder_test.cpp policy_config_test.cpp act_policy_test.cpp track_stream_test.cpp
  LIBS histpol_policy histpol_optim TIMEOUT 180)
