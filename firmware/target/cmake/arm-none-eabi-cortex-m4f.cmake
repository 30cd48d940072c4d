# Toolchain: bare-metal Cortex-M4F (ARMv7E-M, single-precision FPv4-SP, hard
# float ABI) with Debian's gcc-arm-none-eabi + newlib.
#
#   cmake --preset m4                      (CMakePresets.json)
#   cmake -S . -B build-m4 -G Ninja \
#         -DCMAKE_TOOLCHAIN_FILE=firmware/target/cmake/arm-none-eabi-cortex-m4f.cmake
#
# apt packages: gcc-arm-none-eabi libnewlib-arm-none-eabi
#               libstdc++-arm-none-eabi-newlib qemu-system-arm
#
# The generators (cantools, gen_config.py) still run on the build host: only
# the compilers are swapped, Python3 is found on the host as usual.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

find_program(TURBOT_ARM_GCC arm-none-eabi-gcc)
if(NOT TURBOT_ARM_GCC)
  message(FATAL_ERROR
    "arm-none-eabi-gcc not found: apt-get install gcc-arm-none-eabi "
    "libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib")
endif()
get_filename_component(_turbot_arm_bin ${TURBOT_ARM_GCC} DIRECTORY)
set(CMAKE_C_COMPILER ${_turbot_arm_bin}/arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER ${_turbot_arm_bin}/arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER ${_turbot_arm_bin}/arm-none-eabi-gcc)
set(CMAKE_OBJCOPY ${_turbot_arm_bin}/arm-none-eabi-objcopy CACHE FILEPATH "")
set(CMAKE_OBJDUMP ${_turbot_arm_bin}/arm-none-eabi-objdump CACHE FILEPATH "")
set(CMAKE_SIZE ${_turbot_arm_bin}/arm-none-eabi-size CACHE FILEPATH "")
set(CMAKE_NM ${_turbot_arm_bin}/arm-none-eabi-nm CACHE FILEPATH "")

# Compiler checks link a test program; without a startup file and syscalls
# that cannot succeed, so they only build a static library.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# The one ABI of the whole image (libraries included: newlib's multilib for
# thumb/v7e-m+fp/hard is selected by these flags).
set(TURBOT_ARCH_FLAGS "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
# Sections per function/object so --gc-sections drops what the image never
# reaches; no exceptions, no RTTI: the core is built that way and so is
# everything linked with it. -fno-threadsafe-statics: a function-local static
# is initialised by the one control thread (no RTOS, never from an ISR), and
# libstdc++'s __cxa_guard_acquire would drag in the exception runtime (which
# allocates: __cxa_allocate_exception -> malloc, refused by the heap ban).
set(CMAKE_C_FLAGS_INIT "${TURBOT_ARCH_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT
    "${TURBOT_ARCH_FLAGS} -ffunction-sections -fdata-sections -fno-exceptions -fno-rtti \
-fno-threadsafe-statics")
set(CMAKE_ASM_FLAGS_INIT "${TURBOT_ARCH_FLAGS}")
# No crt0 / crti: firmware/target supplies the reset handler and runs the
# init_array itself. The linker script and the heap ban come per image (the
# compile flags above reach the link line too, selecting newlib's
# thumb/v7e-m+fp/hard multilib).
set(CMAKE_EXE_LINKER_FLAGS_INIT "-nostartfiles -Wl,--gc-sections")

# Host programs (Python, the generators) from the host; Eigen is header-only
# and target-neutral, so its CMake package is found on the host as well.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

# Semihosting test images run on the host through QEMU (see
# firmware/target/qemu/run_qemu.py); ctest prefixes every test with it.
set(TURBOT_TARGET_M4F ON)
