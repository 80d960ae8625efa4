# control harnesses (learning): the babbling-dataset loader and the forward-model bundle loader.
cubreach_add_fuzzer(control_dataset SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/control_dataset_fuzz.cc
                    DEPS cubreach::control)
cubreach_add_fuzzer(control_bundle SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/control_bundle_fuzz.cc
                    DEPS cubreach::control)
