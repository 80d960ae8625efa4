# Run by `cmake --install` (apps/CMakeLists.txt): fills in the paths of the systemd unit for
# the prefix being installed to. Expects CUBREACH_UNIT_TEMPLATE, CUBREACH_UNIT_OUT,
# CUBREACH_BINDIR and CUBREACH_SYSCONFDIR (GNUInstallDirs' relative or absolute dirs).
if(IS_ABSOLUTE "${CUBREACH_BINDIR}")
  set(bindir "${CUBREACH_BINDIR}")
else()
  set(bindir "${CMAKE_INSTALL_PREFIX}/${CUBREACH_BINDIR}")
endif()
if(IS_ABSOLUTE "${CUBREACH_SYSCONFDIR}")
  set(sysconfdir "${CUBREACH_SYSCONFDIR}")
elseif(CMAKE_INSTALL_PREFIX STREQUAL "/usr" AND CUBREACH_SYSCONFDIR STREQUAL "etc")
  set(sysconfdir "/etc")  # as GNUInstallDirs does for /usr
else()
  set(sysconfdir "${CMAKE_INSTALL_PREFIX}/${CUBREACH_SYSCONFDIR}")
endif()
set(CUBREACH_INSTALLED_CUBREACHD "${bindir}/cubreachd")
set(CUBREACH_INSTALLED_CONFIG "${sysconfdir}/cubreach/cubreachd.yaml")
configure_file("${CUBREACH_UNIT_TEMPLATE}" "${CUBREACH_UNIT_OUT}" @ONLY)
