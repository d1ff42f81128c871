# learning/: nn (networks with hand-written backprop, Adam) and ppo (PPO with the asymmetric
# design-conditioned actor-critic, runner, checkpoints); env (the locomotion task); later
# distill and export.
# nn and ppo depend on nothing of ours: only Eigen, TBB and the standard library.
add_library(springbok_nn STATIC
  nn/adam.cc
  nn/gaussian.cc
  nn/gru.cc
  nn/layers.cc
  nn/mlp.cc)
target_link_libraries(springbok_nn PUBLIC Eigen3::Eigen TBB::tbb)

add_library(springbok_ppo STATIC
  ppo/actor_critic.cc
  ppo/checkpoint.cc
  ppo/normalizer.cc
  ppo/policy_file.cc
  ppo/ppo.cc
  ppo/rollout_storage.cc
  ppo/runner.cc)
target_link_libraries(springbok_ppo PUBLIC springbok_nn)

add_library(springbok_learning INTERFACE)
target_link_libraries(springbok_learning INTERFACE springbok_robots springbok_nn springbok_ppo)
add_subdirectory(env)
target_link_libraries(springbok_learning INTERFACE springbok_env)
