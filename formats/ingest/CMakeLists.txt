# ingest: the first pipeline stage — RISE / RH20T demonstrations into a validated episode store.
add_library(histpol_ingest sync.cpp ingest.cpp rise_source.cpp rh20t_source.cpp plan_writer.cpp)
target_link_libraries(histpol_ingest PUBLIC histpol_store histpol_rise histpol_pickle histpol_image
                      histpol_npy histpol_base opencv_core opencv_imgcodecs opencv_imgproc opencv_videoio)
histpol_cli_library(histpol_ingest)
