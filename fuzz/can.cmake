# drivers/icub_can harnesses: the frame decoder (random IDs, lengths, payloads), the emulated
# board firmware fed random frames, and the candump log-line parser.
cubreach_add_fuzzer(can_decode SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/can_decode_fuzz.cc
                    DEPS cubreach::drivers)
cubreach_add_fuzzer(can_board SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/can_board_fuzz.cc
                    DEPS cubreach::drivers)
cubreach_add_fuzzer(can_candump SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/can_candump_fuzz.cc
                    DEPS cubreach::drivers)
