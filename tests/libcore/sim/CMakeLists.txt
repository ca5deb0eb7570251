histpol_add_test(NAME sim_test
  SOURCES world_test.cpp render_test.cpp tasks_test.cpp metrics_test.cpp significance_test.cpp record_test.cpp surface_point_test.cpp grasp_attempts_test.cpp pours_test.cpp trial_records_test.cpp trial_end_test.cpp
  LIBS histpol_sim histpol_ingest histpol_store
  TIMEOUT 300)
