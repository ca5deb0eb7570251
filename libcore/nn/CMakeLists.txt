# nn: modules with PyTorch parameter names and layouts, built on autograd.
add_library(histpol_nn
  module.cpp
  init.cpp
  layers.cpp
  attention.cpp
  attention_pool.cpp
  transformer.cpp
  conv.cpp
  positional.cpp
  flat_parameters.cpp
  state_dict.cpp
)
target_include_directories(histpol_nn PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_nn PUBLIC histpol_autograd histpol_safetensors)
target_compile_options(histpol_nn PRIVATE $<$<CONFIG:Release>:-O3>)
