histpol_add_test(NAME runtime_test
  SOURCES safety_test.cpp ensemble_test.cpp track_runner_test.cpp deploy_test.cpp report_test.cpp
  LIBS histpol_runtime histpol_store
  TIMEOUT 300)
