# Benchmarks (print figures; never timed tests): the core's tick on the SIL plant.
add_executable(bench_tick bench_tick.cpp)
target_link_libraries(bench_tick PRIVATE turbot_sim turbot_core)
target_compile_options(bench_tick PRIVATE ${TURBOT_CORE_WARNINGS})
