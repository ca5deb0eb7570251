# policy: the track encoder and the six visuomotor policies (HistACT / HistDP / HistRISE and the
# ACT / DP / RISE baselines), built on autograd and nn.
add_library(histpol_policy
  policy_config.cpp
  batch.cpp
  track_encoder.cpp
  object_shape_encoder.cpp
  object_anchor.cpp
  image_encoder.cpp
  cloud_encoder.cpp
  observation_tokens.cpp
  act_policy.cpp
  diffusion_schedule.cpp
  diffusion_unet.cpp
  diffusion_head.cpp
  diffusion_policy.cpp
  policy_factory.cpp
  bundle.cpp
  track_stream.cpp
)
target_link_libraries(histpol_policy PUBLIC histpol_nn histpol_dataset histpol_perception histpol_store histpol_npy histpol_safetensors
  histpol_base nlohmann_json::nlohmann_json ZLIB::ZLIB)
target_compile_options(histpol_policy PRIVATE $<$<CONFIG:Release>:-O3>)
histpol_cli_library(histpol_policy)
