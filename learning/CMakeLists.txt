# learning/ (nn, ppo, distill, env, export) is built by later issues; the target exists so that
# the dependency direction of DESIGN.md section 1 is fixed from the start.
add_library(springbok_learning INTERFACE)
target_link_libraries(springbok_learning INTERFACE springbok_robots)
