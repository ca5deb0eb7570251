# The policy training loop (`histpol train`): optimisation, validation, checkpoints, loss curves.
add_library(histpol_trainers train.cpp checkpoint.cpp loss_curve.cpp evaluate.cpp grasp_targets.cpp denoising_probe.cpp anchor_probe.cpp export_checkpoint.cpp)
target_include_directories(histpol_trainers PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_trainers PUBLIC histpol_policy histpol_optim histpol_nn histpol_dataset histpol_base
  opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
target_compile_options(histpol_trainers PRIVATE $<$<CONFIG:Release>:-O3>)
histpol_cli_library(histpol_trainers)
