# perception: object-centric 3D point tracking — object selection (prompts with GrabCut, automatic
# table-top clustering, ground-truth masks), point sampling, the tracker (3D / 2D / EE variants,
# online and offline) and the `histpol track` stage.
find_package(Ceres REQUIRED)
find_package(PCL 1.12 REQUIRED COMPONENTS common kdtree search sample_consensus segmentation filters)
add_library(histpol_perception
  rigid_fit.cpp
  depth_fit.cpp
  point_sampling.cpp
  object_selection.cpp
  auto_objects.cpp
  pcl_bridge.cpp
  point_tracker.cpp
  hand_carry.cpp
  object_contacts.cpp
  containment.cpp
  support_prior.cpp
  lost_objects.cpp
  color_model.cpp
  redetection.cpp
  occluder_motion.cpp
  track_file.cpp
  track_stage.cpp
)
target_link_libraries(histpol_perception PUBLIC histpol_geometry histpol_store histpol_safetensors histpol_base
  Ceres::ceres opencv_core opencv_imgproc opencv_video opencv_features2d opencv_imgcodecs opencv_videoio
  ${PCL_LIBRARIES} nlohmann_json::nlohmann_json)
target_include_directories(histpol_perception PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(histpol_perception PRIVATE ${PCL_DEFINITIONS})
histpol_cli_library(histpol_perception)
# PCL's Eigen-aligned point clouds must be compiled with the flags Debian built PCL with.
set_source_files_properties(pcl_bridge.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64;-mtune=generic")
