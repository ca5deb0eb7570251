# sim: the built-in tabletop simulator (world, rasterizer, the paper's seven tasks, scripted
# expert, metrics, ground truth). Recording into the RISE layout lives in histpol_sim_record,
# which is built once formats/rise provides histpol_rise.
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
  env.cpp
)
target_include_directories(histpol_sim PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(histpol_sim PUBLIC histpol_base Eigen3::Eigen opencv_core opencv_imgproc
                      opencv_imgcodecs nlohmann_json::nlohmann_json)
histpol_cli_library(histpol_sim)
