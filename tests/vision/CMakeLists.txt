# Vision tests (ctest -L vision). All of them together run in well under 90 s in a release
# build; they also run under ASan + UBSan.
cubreach_add_test(vision_ellipse_tests LABELS vision
  SOURCES ellipse_fit_test.cc
  DEPS cubreach::vision opencv_imgproc)

cubreach_add_test(vision_color_tests LABELS vision
  SOURCES color_database_test.cc
  DEPS cubreach::vision cubreach_vision_synthetic)

cubreach_add_test(vision_pipeline_tests LABELS vision
  SOURCES pipeline_test.cc
  DEPS cubreach::vision cubreach_vision_synthetic)

cubreach_add_test(vision_detection_tests LABELS vision
  SOURCES detection_accuracy_test.cc
  DEPS cubreach::vision cubreach_vision_synthetic)

cubreach_add_test(vision_stereo_tests LABELS vision
  SOURCES stereo_test.cc
  DEPS cubreach::vision)

cubreach_add_test(vision_realtime_tests LABELS vision
  SOURCES realtime_test.cc
  DEPS cubreach::vision cubreach_vision_synthetic)

cubreach_add_test(vision_cli_tests LABELS vision
  SOURCES cli_test.cc
  DEPS cubreach::vision cubreach_vision_synthetic opencv_imgcodecs)
add_dependencies(vision_cli_tests cubreach)
