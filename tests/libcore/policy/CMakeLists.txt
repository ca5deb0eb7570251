histpol_add_test(NAME policy_test
  SOURCES track_encoder_test.cpp policy_config_test.cpp act_policy_test.cpp track_stream_test.cpp
    diffusion_head_test.cpp cloud_encoder_test.cpp diffusion_policy_test.cpp wrist_camera_test.cpp
    image_dropout_test.cpp object_shape_test.cpp object_anchor_test.cpp
  LIBS histpol_policy histpol_optim TIMEOUT 400)

# Training-step timing of the diffusion policies (docs/policies.md); not a test.
add_executable(bench_diffusion_policy bench_diffusion_policy.cpp)
target_link_libraries(bench_diffusion_policy PRIVATE histpol_policy histpol_optim)
