# Google Benchmark programs. Each reports time per call and heap allocations per iteration.
add_executable(engine_bench engine_bench.cc)
target_link_libraries(engine_bench PRIVATE springbok_robots springbok_test_support
                      springbok_alloc_counter benchmark::benchmark)
add_executable(learning_bench learning_bench.cc)
target_link_libraries(learning_bench PRIVATE springbok_ppo springbok_alloc_counter
                      benchmark::benchmark)
add_executable(design_bench design_bench.cc)
target_link_libraries(design_bench PRIVATE springbok_bo springbok_alloc_counter benchmark::benchmark)

# springbok and MuJoCo stepping the same robot side by side (robots::WriteMjcf), in one run.
find_package(mujoco REQUIRED)
add_executable(mujoco_compare mujoco_compare.cc)
target_link_libraries(mujoco_compare PRIVATE springbok_robots mujoco::mujoco benchmark::benchmark)
add_executable(env_bench env_bench.cc)
target_link_libraries(env_bench PRIVATE springbok_env springbok_alloc_counter benchmark::benchmark)
