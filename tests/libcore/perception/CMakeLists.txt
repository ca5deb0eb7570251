histpol_add_test(NAME perception_test
  SOURCES synthetic_scene.cpp tracker_test.cpp object_selection_test.cpp track_stage_test.cpp rigid_fit_test.cpp
    depth_fit_test.cpp occluder_motion_test.cpp color_model_test.cpp
  LIBS histpol_perception histpol_rise histpol_ingest
  TIMEOUT 300)
