cubreach_add_test(core_tests LABELS core
  SOURCES config_schema_test.cc daemon_config_test.cc atomic_file_test.cc bounded_file_test.cc
          numeric_table_test.cc log_test.cc
  DEPS cubreach::core cubreach_app_common)
