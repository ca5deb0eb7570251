# Policy benchmarks (docs/benchmarks.md "Policies"): training-step time of HistACT vs ACT, and
# HistACT's per-query latency as the track history grows.
add_executable(bench_policy bench_policy.cpp)
target_link_libraries(bench_policy PRIVATE histpol_policy histpol_optim benchmark::benchmark)
target_compile_options(bench_policy PRIVATE $<$<CONFIG:Release>:-O3>)
set_target_properties(bench_policy PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
