# vision: colour database (H–S histograms with a value range), segmentation, blob detection,
# ellipse/ fitters (EDFE, B2AC, Halíř–Flusser), the one-pass multi-object pipeline, stereo
# triangulation and stereo calibration from a chessboard. Depends on core, rt and hal
# (StereoFrame, CameraIntrinsics), OpenCV and Eigen; never on drivers, control or sim.
cubreach_add_library(vision
  SOURCES
    blob.cc
    camera_matrix.cc
    chessboard_calibration.cc
    color_database.cc
    color_model.cc
    detection.cc
    ellipse/ellipse.cc
    ellipse/fit.cc
    image_io.cc
    pipeline.cc
    point_list.cc
    stereo.cc
  PUBLIC_DEPS cubreach::core cubreach::rt cubreach::hal Eigen3::Eigen opencv_core opencv_imgproc
  PRIVATE_DEPS opencv_imgcodecs opencv_calib3d)

# Synthetic scenes for the vision tests and benchmarks (not installed, not in the library).
add_library(cubreach_vision_synthetic STATIC testing/synthetic_scene.cc)
target_include_directories(cubreach_vision_synthetic PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cubreach_vision_synthetic PUBLIC opencv_core opencv_imgproc
                      PRIVATE cubreach_build_options)
