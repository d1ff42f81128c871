add_library(springbok_robots STATIC
  anymal_c.cc
  cam_knee.cc
  mjcf_export.cc
  standing.cc
  urdf_import.cc
)
target_link_libraries(springbok_robots PUBLIC springbok_engine)
# Debian's urdfdom exports imported targets; urdfdom::urdfdom_model brings console_bridge and the
# TinyXML it parses with.
find_package(urdfdom REQUIRED)
target_link_libraries(springbok_robots PRIVATE urdfdom::urdfdom_model)
