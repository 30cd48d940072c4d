# One executable per test_*.cpp, each registered with ctest. Tests that only
# need the core (not the OS or the plant) are named test_core_*.cpp so the
# Cortex-M4F build can run the same files under semihosting.
file(GLOB TURBOT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${TURBOT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE turbot_core)
  if(TARGET turbot_sim)
    target_link_libraries(${name} PRIVATE turbot_sim)
  endif()
  if(TARGET turbot_hal_linux AND name MATCHES "^test_hal_linux")
    target_link_libraries(${name} PRIVATE turbot_hal_linux)
  endif()
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    TURBOT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  if(name STREQUAL "test_protocol_vectors")
    add_custom_command(
      OUTPUT ${TURBOT_GEN_DIR}/vector_dispatch.inc
      COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/firmware/tools/gen_vector_test.py
              ${TURBOT_DBC} ${TURBOT_GEN_DIR}/vector_dispatch.inc
      DEPENDS ${TURBOT_DBC} ${CMAKE_SOURCE_DIR}/firmware/tools/gen_vector_test.py
      VERBATIM)
    target_sources(${name} PRIVATE ${TURBOT_GEN_DIR}/vector_dispatch.inc)
  endif()
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
endforeach()
