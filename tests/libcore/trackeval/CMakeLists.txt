histpol_add_test(NAME trackeval_test
  SOURCES oracle_tracks_test.cpp containment_test.cpp
  LIBS histpol_trackeval histpol_ingest histpol_sim histpol_store
  TIMEOUT 300)
