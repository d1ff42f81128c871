add_library(springbok_engine STATIC
  aba.cc
  actuation.cc
  arrow_factor.cc
  crba.cc
  data.cc
  kinematics.cc
  model.cc
  rnea.cc
  step.cc
)
target_link_libraries(springbok_engine PUBLIC springbok_terrains Eigen3::Eigen)
