# Tests, one folder per module; each test carries the module's ctest label
# (ctest -L anfis, ctest -L can, ...). Folders appear as their modules land.
foreach(module core rt hal kinematics anfis vision sim can control daemon apps)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
