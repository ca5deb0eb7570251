histpol_add_test(NAME dataset_test
  SOURCES dataset_test.cpp wrist_dataset_test.cpp ${CMAKE_SOURCE_DIR}/tests/formats/ingest/rise_fixture.cpp
  LIBS histpol_dataset histpol_ingest histpol_perception histpol_rise histpol_sim)
histpol_add_test(NAME image_warp_test SOURCES image_warp_test.cpp LIBS histpol_dataset histpol_sim)
