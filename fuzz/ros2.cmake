# ros2 harnesses: the CDR decoders of every message type, and the MCAP reader on any file.
cubreach_add_fuzzer(ros2_cdr SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/ros2_cdr_fuzz.cc
                    DEPS cubreach::ros2)
cubreach_add_fuzzer(ros2_mcap SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/ros2_mcap_fuzz.cc
                    DEPS cubreach::ros2)
