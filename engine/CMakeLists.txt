add_library(springbok_engine STATIC
  aba.cc
  actuation.cc
  arrow_factor.cc
  body_collision.cc
  contact_solver.cc
  crba.cc
  data.cc
  foot_collision.cc
  joint_spring.cc
  kinematics.cc
  model.cc
  rnea.cc
  step.cc
)
target_link_libraries(springbok_engine PUBLIC springbok_terrains Eigen3::Eigen)

# FCL adapter. The engine no longer uses FCL: body shapes collide analytically with the exact
# terrain surface (engine/body_collision.h). The adapter stays a separate library, linked by its
# own test only (tests/engine/fcl_adapter_test.cc), for side-by-side checks of the narrow phase.
# Debian's libfcl is built for generic x86-64, and Eigen types of 16-byte-multiple size change
# layout under -march=native, so the one file that includes FCL is compiled for the generic
# architecture (the later -march wins), talks to the rest through plain types, and is a shared
# library with hidden symbols so that its inline Eigen code stays its own (engine/fcl_adapter.h).
find_package(fcl REQUIRED)
add_library(springbok_fcl_adapter SHARED fcl_adapter.cc)
set_source_files_properties(fcl_adapter.cc PROPERTIES
  COMPILE_OPTIONS "-march=x86-64;-mtune=generic")
set_target_properties(springbok_fcl_adapter PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_link_libraries(springbok_fcl_adapter PRIVATE fcl)
