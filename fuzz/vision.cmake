# vision: the colour-database loader, the "x y" point-line parser (fit-ellipse's input) and
# the ellipse fitters on arbitrary coordinates.
cubreach_add_fuzzer(vision_color_db SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/vision_color_db_fuzz.cc DEPS cubreach::vision)
cubreach_add_fuzzer(vision_points SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/vision_points_fuzz.cc DEPS cubreach::vision)
cubreach_add_fuzzer(vision_fit SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/vision_fit_fuzz.cc DEPS cubreach::vision)
