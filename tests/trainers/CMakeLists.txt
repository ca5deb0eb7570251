histpol_add_test(NAME trainers_test
  SOURCES train_fixture.cpp train_test.cpp export_test.cpp evaluate_test.cpp grasp_targets_test.cpp denoising_probe_test.cpp anchor_probe_test.cpp wrist_export_test.cpp ${CMAKE_SOURCE_DIR}/tests/formats/ingest/rise_fixture.cpp
  LIBS histpol_trainers histpol_runtime histpol_policy histpol_dataset histpol_ingest histpol_perception histpol_rise histpol_sim
  TIMEOUT 300)
