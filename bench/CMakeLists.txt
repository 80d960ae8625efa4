# Benchmarks: each prints its figures side by side with its anchor, from the same run.
foreach(module rt anfis vision sim can reach daemon dds)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
