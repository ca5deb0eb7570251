# store: histpol's canonical episode store (docs/formats.md) — manifest, streaming writer,
# memory-mapped reader and the invariant checker behind `histpol validate`.
add_library(histpol_store store_types.cpp store_reader.cpp store_writer.cpp store_validate.cpp store_inspect.cpp)
target_link_libraries(histpol_store PUBLIC histpol_image histpol_npy histpol_base Eigen3::Eigen
                      opencv_core opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
histpol_cli_library(histpol_store)
