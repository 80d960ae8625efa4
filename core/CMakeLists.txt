# core: what every other folder shares — typed YAML config, logging set-up, atomic files, bounded
# reads of named files and numeric tables.
cubreach_add_library(core
  SOURCES config_schema.cc log.cc atomic_file.cc bounded_file.cc numeric_table.cc
  PUBLIC_DEPS yaml-cpp fmt::fmt spdlog::spdlog
  PRIVATE_DEPS PkgConfig::SYSTEMD)
