# Online tracker latency per frame (the deploy runtime's tracking thread) and offline throughput.
add_executable(bench_tracker bench_tracker.cpp)
target_link_libraries(bench_tracker PRIVATE histpol_perception histpol_store)
set_target_properties(bench_tracker PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
# Per-object, per-frame accuracy timelines against the simulator's ground truth (development aid).
add_executable(track_diagnose track_diagnose.cpp)
target_link_libraries(track_diagnose PRIVATE histpol_perception histpol_store histpol_sim)
set_target_properties(track_diagnose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
