add_library(springbok_robots STATIC
  anymal_c.cc
  cam_knee.cc
  mjcf_export.cc
  standing.cc
)
target_link_libraries(springbok_robots PUBLIC springbok_engine)
