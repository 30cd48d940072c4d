# firmware/target: the core on a Cortex-M4F (cross build only; preset `m4`).
#
#   <build>/firmware/target/test_core_*.elf   the core's unit tests, run on
#                                             QEMU mps2-an386 by ctest (m4/...)
#   <build>/firmware/target/turbot-bench-tick.elf  Unit::tick() cost (QEMU,
#                                             -icount), `turbot bench embedded`
#   <build>/firmware/target/turbot-fw-g474.elf     STM32G474RE image (links,
#                                             not run: peripheral stubs)
#   <build>/firmware/target/turbot-core-audit.elf  the WHOLE core archive,
#                                             linked without --gc-sections, so
#                                             the heap ban sees every function
#
# Every image is linked with the heap ban (tools/check_no_heap.py): a
# reference to malloc/new/free/... anywhere is a link error; the canary
# ctests (m4/heap_canary_*) prove it by building deliberately bad objects.
if(NOT TURBOT_TARGET_M4F)
  message(FATAL_ERROR "firmware/target needs the Cortex-M4F toolchain file "
                      "(cmake --preset m4)")
endif()
if(TURBOT_HOST_TOOLS)
  message(FATAL_ERROR "the Cortex-M4F build needs -DTURBOT_HOST_TOOLS=OFF (the preset sets it)")
endif()

set(TURBOT_TARGET_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(TURBOT_LD_DIR ${CMAKE_CURRENT_SOURCE_DIR}/ld)
set(TURBOT_TARGET_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wdouble-promotion -Werror)

# ---- The heap ban: one symbol list (check_no_heap.py), applied at link time
# (--wrap to undefined symbols) and checked again on the linked image.
set(TURBOT_CHECK_NO_HEAP ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_no_heap.py)
execute_process(
  COMMAND ${Python3_EXECUTABLE} ${TURBOT_CHECK_NO_HEAP} --print-wrap-options
  OUTPUT_VARIABLE TURBOT_NO_HEAP_LINK_OPTIONS OUTPUT_STRIP_TRAILING_WHITESPACE
  COMMAND_ERROR_IS_FATAL ANY)

function(turbot_ban_heap target)
  target_link_options(${target} PRIVATE ${TURBOT_NO_HEAP_LINK_OPTIONS})
  add_custom_command(
    TARGET ${target} POST_BUILD
    COMMAND ${Python3_EXECUTABLE} ${TURBOT_CHECK_NO_HEAP} --nm ${CMAKE_NM}
            --objdump ${CMAKE_OBJDUMP} $<TARGET_FILE:${target}>
    VERBATIM)
endfunction()

# ---- Runtime shared by every image: start-up, C/C++ support hooks.
add_library(turbot_target_runtime OBJECT runtime/start.cpp runtime/cxx_support.cpp)
target_include_directories(turbot_target_runtime PUBLIC ${TURBOT_TARGET_DIR})
target_compile_options(turbot_target_runtime PRIVATE ${TURBOT_TARGET_WARNINGS})

# QEMU mps2-an386 board: semihosting console/exit, vector table.
add_library(turbot_board_mps2 OBJECT qemu/board_mps2_an386.cpp runtime/semihosting.cpp
                                     runtime/tiny_printf.cpp)
target_include_directories(turbot_board_mps2 PUBLIC ${TURBOT_TARGET_DIR})
target_compile_options(turbot_board_mps2 PRIVATE ${TURBOT_TARGET_WARNINGS})

# turbot_m4_image(<name> BOARD mps2|g474 SOURCES ... [LIBS ...] [STACK bytes])
function(turbot_m4_image name)
  cmake_parse_arguments(IMG "" "BOARD;STACK" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${IMG_SOURCES})
  set_target_properties(${name} PROPERTIES SUFFIX ".elf")
  if(IMG_BOARD STREQUAL "mps2")
    set(ld ${TURBOT_LD_DIR}/mps2_an386.ld)
    target_link_libraries(${name} PRIVATE turbot_board_mps2)
  elseif(IMG_BOARD STREQUAL "g474")
    set(ld ${TURBOT_LD_DIR}/stm32g474re.ld)
    target_link_libraries(${name} PRIVATE turbot_board_g474 turbot_g474_logic)
  else()
    message(FATAL_ERROR "turbot_m4_image(${name}): BOARD must be mps2 or g474")
  endif()
  target_link_libraries(${name} PRIVATE turbot_target_runtime ${IMG_LIBS})
  if(IMG_STACK)
    target_link_options(${name} PRIVATE "LINKER:--defsym=__stack_size=${IMG_STACK}")
  endif()
  target_link_options(${name} PRIVATE "-T${ld}" "-L${TURBOT_LD_DIR}"
                      "LINKER:-Map=$<TARGET_FILE_DIR:${name}>/${name}.map")
  set_property(TARGET ${name} APPEND PROPERTY LINK_DEPENDS ${ld} ${TURBOT_LD_DIR}/sections.ld)
  turbot_ban_heap(${name})
endfunction()

# Stack reserved in every image: the tick's measured high-water mark plus
# margin (turbot-bench-tick.elf prints it; see firmware/target/README.md).
set(TURBOT_M4_STACK_BYTES 4096)

add_subdirectory(stm32g474)

# ---- The core's unit tests on the Cortex-M4F: the same files as the host's
# (firmware/tests/test_core_*.cpp, no OS, printf only), one image each, run
# by ctest under QEMU through the runner (pass = exit 0 and one summary line
# "N passed, 0 failed" with N > 0).
find_program(TURBOT_QEMU_ARM qemu-system-arm)
if(NOT TURBOT_QEMU_ARM)
  # Tests are still registered: they fail loudly (runner exit 2), never skip.
  message(WARNING "qemu-system-arm not found: the m4/ tests will fail (apt-get install "
                  "qemu-system-arm)")
  set(TURBOT_QEMU_ARM qemu-system-arm)
endif()
set(TURBOT_RUN_QEMU ${CMAKE_CURRENT_SOURCE_DIR}/qemu/run_qemu.py)

file(GLOB TURBOT_M4_TESTS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/firmware/tests/test_core_*.cpp)
foreach(src ${TURBOT_M4_TESTS})
  get_filename_component(name ${src} NAME_WE)
  # Tests keep big fixtures on the stack: 64 KiB (the firmware's own stack is
  # sized from the tick's measured high-water mark instead).
  turbot_m4_image(${name} BOARD mps2 SOURCES ${src} LIBS turbot_core STACK 65536)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/firmware/tests)
  target_compile_definitions(${name} PRIVATE TURBOT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_test(NAME m4/${name}
           COMMAND ${Python3_EXECUTABLE} ${TURBOT_RUN_QEMU} --qemu ${TURBOT_QEMU_ARM}
                   --timeout 300 $<TARGET_FILE:${name}>)
  set_tests_properties(m4/${name} PROPERTIES TIMEOUT 320 LABELS m4)
endforeach()

# Tests of the board code that has no registers (tests/test_target_*.cpp):
# the flash double-word assembler under the real ParamStore, the loop monitor.
file(GLOB TURBOT_M4_TARGET_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_target_*.cpp)
foreach(src ${TURBOT_M4_TARGET_TESTS})
  get_filename_component(name ${src} NAME_WE)
  turbot_m4_image(${name} BOARD mps2 SOURCES ${src} LIBS turbot_g474_logic turbot_core
                  STACK 65536)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/firmware/tests)
  target_compile_options(${name} PRIVATE ${TURBOT_TARGET_WARNINGS})
  add_test(NAME m4/${name}
           COMMAND ${Python3_EXECUTABLE} ${TURBOT_RUN_QEMU} --qemu ${TURBOT_QEMU_ARM}
                   --timeout 300 $<TARGET_FILE:${name}>)
  set_tests_properties(m4/${name} PROPERTIES TIMEOUT 320 LABELS m4)
endforeach()

# ---- The whole core, every object of the archive kept (no --gc-sections):
# proves no core function references the heap, reachable or not.
turbot_m4_image(turbot-core-audit BOARD mps2 SOURCES canary/audit_main.cpp)
target_link_options(turbot-core-audit PRIVATE "LINKER:--no-gc-sections")
target_link_libraries(turbot-core-audit PRIVATE
                      "-Wl,--whole-archive" turbot_core turbot_protocol "-Wl,--no-whole-archive")

# ---- Heap-ban canaries: deliberately bad objects that must NOT link. Each
# is built by its ctest (not by `all`), which passes only if the build fails
# with the ban's own diagnostic; the clean canary must build, so a failure is
# the ban's doing and not a broken harness.
set(TURBOT_CANARIES malloc calloc realloc free new new_array new_nothrow delete strdup)
foreach(kind clean ${TURBOT_CANARIES})
  turbot_m4_image(heap_canary_${kind} BOARD mps2 SOURCES canary/heap_canary.cpp
                  LIBS turbot_core)
  string(TOUPPER ${kind} kind_upper)
  target_compile_definitions(heap_canary_${kind} PRIVATE CANARY_${kind_upper})
  set_target_properties(heap_canary_${kind} PROPERTIES EXCLUDE_FROM_ALL ON)
  add_test(NAME m4/heap_canary_${kind}
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target heap_canary_${kind})
  # One build at a time in this tree (ninja's log is not shared-safe).
  set_tests_properties(m4/heap_canary_${kind} PROPERTIES RESOURCE_LOCK m4_build RUN_SERIAL ON
                                                         LABELS m4)
endforeach()
set(canary_expect
    malloc "undefined reference to `__wrap_malloc'"
    calloc "undefined reference to `__wrap_calloc'"
    realloc "undefined reference to `__wrap_realloc'"
    free "undefined reference to `__wrap_free'"
    new "undefined reference to `__wrap__Znwj'"
    new_array "undefined reference to `__wrap__Znaj'"
    new_nothrow "undefined reference to `__wrap__ZnwjRKSt9nothrow_t'"
    delete "calls operator delete"
    strdup "undefined reference to `__wrap_strdup'")
while(canary_expect)
  list(POP_FRONT canary_expect kind pattern)
  string(REPLACE "[" "\\[" pattern "${pattern}")
  set_tests_properties(m4/heap_canary_${kind} PROPERTIES WILL_FAIL OFF
                       PASS_REGULAR_EXPRESSION "${pattern}")
endwhile()

add_subdirectory(bench)
