# DART reads the reference URDF independently of us. DART's Debian build uses the generic x86-64
# architecture; its Eigen types would be laid out differently under -march=native, so the DART
# adapter is compiled for the generic architecture and exchanges only plain arrays.
find_package(DART 6.12 REQUIRED COMPONENTS utils-urdf)
add_library(springbok_dart_reference STATIC dart_reference.cc)
target_link_libraries(springbok_dart_reference PRIVATE dart dart-utils-urdf)
target_compile_options(springbok_dart_reference PRIVATE -march=x86-64 -mtune=generic)

springbok_add_test(cam_knee_test cam_knee_test.cc springbok_robots)
# MuJoCo reads our MJCF export (a C API: plain arrays, so no architecture concerns).
find_package(mujoco REQUIRED)
springbok_add_test(mjcf_export_test mjcf_export_test.cc springbok_robots mujoco::mujoco)
springbok_add_test(standing_test standing_test.cc springbok_robots springbok_alloc_counter)
springbok_add_test(anymal_c_test anymal_c_test.cc springbok_robots springbok_dart_reference)
# The URDF importer; links urdfdom itself for the TinyXML DOM the rotated-variant test edits.
find_package(urdfdom REQUIRED)
springbok_add_test(urdf_import_test urdf_import_test.cc springbok_robots urdfdom::urdfdom_model)
