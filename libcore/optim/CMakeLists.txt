# optim: AdamW, SGD, LR schedule, clipping and EMA over flat parameter buffers.
add_library(histpol_optim optim.cpp)
target_include_directories(histpol_optim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_optim PUBLIC histpol_nn)
target_compile_options(histpol_optim PRIVATE $<$<CONFIG:Release>:-O3>)
