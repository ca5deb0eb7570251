# Simulator rendering and stepping speed (docs/benchmarks.md, section "Simulator").
add_executable(bench_sim bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE histpol_sim benchmark::benchmark)
set_target_properties(bench_sim PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
