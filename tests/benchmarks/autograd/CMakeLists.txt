# The training-step benchmark of docs/benchmarks.md ("Autograd training step").
add_executable(bench_autograd bench_train_step.cpp bench_models.cpp)
target_link_libraries(bench_autograd PRIVATE histpol_optim)
target_compile_options(bench_autograd PRIVATE $<$<CONFIG:Release>:-O3>)

# The PyTorch cross-check's C++ half (scripts/crosscheck_autograd_torch.sh); not a test.
add_executable(autograd_torch_crosscheck torch_crosscheck.cpp)
target_link_libraries(autograd_torch_crosscheck PRIVATE histpol_nn histpol_safetensors)

# Per-layer times of the CNN's convolutions on each float32 path (docs/benchmarks.md).
add_executable(bench_conv_layers bench_conv_layers.cpp)
target_link_libraries(bench_conv_layers PRIVATE histpol_autograd)
target_compile_options(bench_conv_layers PRIVATE $<$<CONFIG:Release>:-O3>)
