# runtime: `histpol deploy` — the policy runtime (sync/async online tracking, temporal
# ensembling, safety filter and watchdog), closed-loop evaluation on the simulator, the report.
add_library(histpol_runtime safety.cpp ensemble.cpp track_runner.cpp oracle_tracks.cpp deploy_runtime.cpp scripted_policy.cpp
  report.cpp deploy.cpp bundle_policy.cpp)
target_link_libraries(histpol_runtime PUBLIC histpol_policy histpol_sim histpol_dataset histpol_perception histpol_store histpol_base
  Threads::Threads opencv_core opencv_imgproc nlohmann_json::nlohmann_json)
histpol_cli_library(histpol_runtime)
