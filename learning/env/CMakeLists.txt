# learning/env: the batched, design-conditioned locomotion task (DESIGN.md section 5). It uses the
# vector-env interface of learning/ppo (header only) and the robots, engine and terrains libraries.
find_package(yaml-cpp REQUIRED)
add_library(springbok_env STATIC
  config.cc
  ftg.cc
  leg_ik.cc
  locomotion_env.cc
  observation.cc
  rewards.cc)
target_link_libraries(springbok_env PUBLIC springbok_robots springbok_terrains Eigen3::Eigen
                      TBB::tbb yaml-cpp)
