# control/anfis harnesses: the .fis importer and the JSON model-file loader.
cubreach_add_fuzzer(anfis_fis SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/anfis_fis_fuzz.cc
                    DEPS cubreach::control)
cubreach_add_fuzzer(anfis_model SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/anfis_model_fuzz.cc
                    DEPS cubreach::control)
