find_package(CLI11 REQUIRED)

add_library(springbok_tools STATIC
  eval_command.cc
  optimize_command.cc
  robot_command.cc
  terrain_spec.cc
  throughput.cc
  train_command.cc
)
# Trained teachers shipped with the project (policies/README.md).
target_compile_definitions(springbok_tools PRIVATE
  SPRINGBOK_POLICY_DIR="${PROJECT_SOURCE_DIR}/policies")
target_link_libraries(springbok_tools PUBLIC springbok_design springbok_robots springbok_terrains TBB::tbb)

add_executable(springbok springbok.cc)
target_link_libraries(springbok PRIVATE springbok_tools CLI11::CLI11)
