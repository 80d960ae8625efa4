# Install rules and an exported CMake package, so that `find_package(cubreach)` works.
include(CMakePackageConfigHelpers)

get_property(cubreach_libraries GLOBAL PROPERTY CUBREACH_LIBRARIES)
install(TARGETS ${cubreach_libraries} EXPORT cubreachTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
foreach(folder core rt ros2 hal kinematics drivers vision control sim dds)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${folder}/
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/cubreach/${folder}
          FILES_MATCHING PATTERN "*.h")
endforeach()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/
        DESTINATION ${CMAKE_INSTALL_DATADIR}/cubreach/config
        PATTERN "systemd" EXCLUDE)

install(EXPORT cubreachTargets NAMESPACE cubreach::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cubreach)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/cubreachConfig.cmake.in
  ${PROJECT_BINARY_DIR}/cubreachConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cubreach)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/cubreachConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/cubreachConfig.cmake
              ${PROJECT_BINARY_DIR}/cubreachConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cubreach)
