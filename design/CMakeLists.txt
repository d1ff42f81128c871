# design/ (GP, acquisition, BO loop, objective, sweep) is built by later issues; the target exists
# so that the dependency direction of DESIGN.md section 1 is fixed from the start.
add_library(springbok_design INTERFACE)
target_link_libraries(springbok_design INTERFACE springbok_learning)
