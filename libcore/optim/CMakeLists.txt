# optim: AdamW, SGD, LR schedule, clipping and EMA over flat parameter buffers.
add_library(histpol_optim optim.cpp)
target_include_directories(histpol_optim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_optim PUBLIC histpol_nn)
# -fno-math-errno: sqrt sets no errno, so the AdamW update vectorises (its arguments are >= 0).
target_compile_options(histpol_optim PRIVATE $<$<CONFIG:Release>:-O3> -fno-math-errno)
