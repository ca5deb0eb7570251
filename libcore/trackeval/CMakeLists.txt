# trackeval: scoring tracks against the simulator's ground truth, and oracle tracks from it (`histpol track-eval`).
add_library(histpol_trackeval track_eval.cpp oracle_tracks.cpp)
target_link_libraries(histpol_trackeval PUBLIC histpol_perception histpol_sim histpol_store nlohmann_json::nlohmann_json)
histpol_cli_library(histpol_trackeval)
