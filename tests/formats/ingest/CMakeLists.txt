histpol_add_test(NAME ingest_test
  SOURCES rise_fixture.cpp ingest_rise_test.cpp ingest_bad_input_test.cpp ingest_rh20t_test.cpp sync_test.cpp
          ingest_crash_test.cpp
  LIBS histpol_ingest histpol_store
  TIMEOUT 300)
