# STM32G474 board: HAL on FDCAN1 / HRTIM1 / TIMx encoders / ADC1-2 / flash,
# and the image turbot-fw-g474.elf (links; not run: no part in CI).
# Register-free parts, also linked into the QEMU tests (tests/test_target_*).
add_library(turbot_g474_logic OBJECT dword_assembler.cpp loop_monitor.cpp)
target_include_directories(turbot_g474_logic PUBLIC ${TURBOT_TARGET_DIR})
target_link_libraries(turbot_g474_logic PUBLIC turbot_core)
target_compile_options(turbot_g474_logic PRIVATE ${TURBOT_TARGET_WARNINGS})

add_library(turbot_board_g474 OBJECT
            board_g474.cpp system_clock.cpp fdcan_can.cpp hrtim_motors.cpp
            quadrature_encoders.cpp pot_adc.cpp flash_nvm.cpp)
target_include_directories(turbot_board_g474 PUBLIC ${TURBOT_TARGET_DIR})
target_link_libraries(turbot_board_g474 PUBLIC turbot_core turbot_g474_logic)
target_compile_options(turbot_board_g474 PRIVATE ${TURBOT_TARGET_WARNINGS})

turbot_m4_image(turbot-fw-g474 BOARD g474 SOURCES main_g474.cpp LIBS turbot_core
                STACK ${TURBOT_M4_STACK_BYTES})
target_compile_options(turbot-fw-g474 PRIVATE ${TURBOT_TARGET_WARNINGS})
add_custom_command(TARGET turbot-fw-g474 POST_BUILD
                   COMMAND ${CMAKE_SIZE} -A -d $<TARGET_FILE:turbot-fw-g474>
                   COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:turbot-fw-g474>
                           $<TARGET_FILE_DIR:turbot-fw-g474>/turbot-fw-g474.bin
                   VERBATIM)
