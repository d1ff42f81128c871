# springbok_terrains: heightfields, procedural terrain generators, the curriculum grid and
# exporters. Depends on nothing of ours (DESIGN.md section 4).
add_library(springbok_terrains STATIC
  atomic_file.cc
  curriculum.cc
  export.cc
  generators.cc
  heightfield.cc
)
target_link_libraries(springbok_terrains PUBLIC Eigen3::Eigen)
