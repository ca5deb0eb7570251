# dataset: track datasets for policy training (`histpol dataset`) — cached observations, track
# histories with random-drop augmentation and pre-loaded memory, action chunks, normalisation.
add_library(histpol_dataset rotation6d.cpp normalization.cpp observation.cpp dataset_builder.cpp dataset_reader.cpp image_warp.cpp)
target_link_libraries(histpol_dataset PUBLIC histpol_perception histpol_store histpol_npy histpol_geometry histpol_base
  opencv_core opencv_imgproc nlohmann_json::nlohmann_json)
histpol_cli_library(histpol_dataset)
