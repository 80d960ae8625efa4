# Vision benchmarks: the pipeline per stereo pair beside the bare OpenCV chain, and the
# ellipse fitters beside OpenCV's three, each with its anchor measured in the same run.
add_executable(vision_pipeline_bench pipeline_bench.cc)
target_link_libraries(vision_pipeline_bench PRIVATE cubreach::vision cubreach_vision_synthetic
                      CLI11::CLI11 cubreach_build_options)
set_target_properties(vision_pipeline_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

add_executable(vision_ellipse_bench ellipse_bench.cc)
target_link_libraries(vision_ellipse_bench PRIVATE cubreach::vision opencv_imgproc CLI11::CLI11
                      cubreach_build_options)
set_target_properties(vision_ellipse_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
