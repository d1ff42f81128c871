# Google Benchmark programs. Each reports time per call and heap allocations per iteration.
add_executable(engine_bench engine_bench.cc)
target_link_libraries(engine_bench PRIVATE springbok_robots springbok_test_support
                      springbok_alloc_counter benchmark::benchmark)
