# Replaces the global operator new to count allocations (tests/support/allocation_counter.h):
# for the test executables that show real-time code allocates nothing.
add_library(cubreach_test_allocation_counter OBJECT support/allocation_counter.cc)
target_include_directories(cubreach_test_allocation_counter PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cubreach_test_allocation_counter PRIVATE cubreach_build_options)

# Tests, one folder per module; each test carries the module's ctest label
# (ctest -L anfis, ctest -L can, ...). Folders appear as their modules land.
foreach(module core rt ros2 hal kinematics anfis vision sim can shm_camera cv_camera control dds daemon apps)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
