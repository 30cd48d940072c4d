cmake_minimum_required(VERSION 3.25)
project(turbot LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 11)
# Host libraries are PIC (the SIL library is a shared object); bare-metal code
# is not (PIC would address every global through a GOT).
if(NOT CMAKE_CROSSCOMPILING)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(TURBOT_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(TURBOT_HOST_TOOLS "Build the Linux process, SIL library and host tests (off for MCU cross builds)" ON)

if(TURBOT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(firmware/tools/python_env.cmake)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

enable_testing()
add_subdirectory(firmware)
# Cortex-M4F cross build (preset m4): startup, linker scripts, semihosting
# test images under QEMU, the STM32G474 image and the heap ban.
if(CMAKE_CROSSCOMPILING)
  add_subdirectory(firmware/target)
endif()
