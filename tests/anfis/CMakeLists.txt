# control/anfis tests (ctest -L anfis).
set(ANFIS_TEST_DEPS cubreach::control)

cubreach_add_test(anfis_model_test LABELS anfis SOURCES model_test.cc DEPS ${ANFIS_TEST_DEPS})
cubreach_add_test(anfis_vector_kernels_test LABELS anfis SOURCES vector_kernels_test.cc
                  DEPS ${ANFIS_TEST_DEPS})
cubreach_add_test(anfis_rt_test LABELS anfis SOURCES rt_test.cc
                  DEPS ${ANFIS_TEST_DEPS} cubreach_test_allocation_counter)
cubreach_add_test(anfis_training_test LABELS anfis SOURCES training_test.cc DEPS ${ANFIS_TEST_DEPS})
cubreach_add_test(anfis_structure_test LABELS anfis SOURCES structure_test.cc DEPS ${ANFIS_TEST_DEPS})
cubreach_add_test(anfis_io_test LABELS anfis SOURCES io_test.cc DEPS ${ANFIS_TEST_DEPS})
cubreach_add_test(anfis_fuzzylite_test LABELS anfis SOURCES fuzzylite_test.cc
                  DEPS ${ANFIS_TEST_DEPS} PkgConfig::FUZZYLITE)
cubreach_add_test(anfis_rls_test LABELS anfis SOURCES rls_test.cc DEPS ${ANFIS_TEST_DEPS})
cubreach_add_test(anfis_cli_test LABELS anfis SOURCES cli_test.cc DEPS ${ANFIS_TEST_DEPS})
add_dependencies(anfis_cli_test cubreach)
