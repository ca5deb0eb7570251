# autograd: tensors, reverse-mode autodiff and the differentiable ops the policies train with.
add_library(histpol_autograd
  storage.cpp
  small_alloc.cpp
  tensor.cpp
  parallel.cpp
  gemm_kernel.cpp
  conv_kernel.cpp
  conv_nhwc.cpp
  variable.cpp
  ops_elementwise.cpp
  ops_reduce.cpp
  ops_matmul.cpp
  ops_norm.cpp
  ops_shape.cpp
  ops_index.cpp
  ops_conv.cpp
  ops_conv_channels_last.cpp
  ops_misc.cpp
  ops_attention.cpp
  ops_attention_pool.cpp
  ops_mha.cpp
  ops_loss.cpp
  gradcheck.cpp
)
target_include_directories(histpol_autograd PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_autograd PUBLIC histpol_base Eigen3::Eigen Threads::Threads)
# Release builds of the whole engine use -O3; -ffast-math is avoided on purpose (NaN handling
# and reduction order must match the float64 gradient checks).
target_compile_options(histpol_autograd PRIVATE $<$<CONFIG:Release>:-O3>)
