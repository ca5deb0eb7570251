# sim: the built-in tabletop simulator (world, rasterizer, the paper's seven tasks, scripted
# expert, metrics, ground truth, and recording into the RISE layout through formats/rise).
add_library(histpol_sim
  texture.cpp
  mesh.cpp
  renderer.cpp
  world.cpp
  task.cpp
  tasks_kitchen.cpp
  tasks_swap.cpp
  tasks_guess.cpp
  expert.cpp
  metrics.cpp
  significance.cpp
  env.cpp
  trial_records.cpp
  ground_truth.cpp
  record.cpp
  view.cpp
  evaluate.cpp
)
target_include_directories(histpol_sim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_sim PUBLIC histpol_base histpol_npy histpol_rise Eigen3::Eigen Threads::Threads
                      opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json)
histpol_cli_library(histpol_sim)
