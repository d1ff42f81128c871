# springbok_bo: Gaussian-process Bayesian optimisation (GP, acquisitions, BayesOpt, Sobol designs,
# test functions, external black-box objectives). Depends on nothing of ours (DESIGN.md section 1):
# Eigen, Boost.Random headers and LBFGS++ (header-only, Debian liblbfgspp-dev).
find_package(Boost 1.74 REQUIRED)
find_path(LBFGSPP_INCLUDE_DIR LBFGSB.h REQUIRED)
add_library(springbok_bo STATIC
  acquisition.cc
  bayes_opt.cc
  gp.cc
  objective_command.cc
  sobol.cc
  test_functions.cc)
target_include_directories(springbok_bo SYSTEM PUBLIC ${LBFGSPP_INCLUDE_DIR})
target_link_libraries(springbok_bo PUBLIC Eigen3::Eigen Boost::headers)

# springbok_objective: evaluating knee designs with a trained policy on the locomotion task
# (objective.h); depends on learning/.
add_library(springbok_objective STATIC objective.cc)
target_link_libraries(springbok_objective PUBLIC springbok_learning)

add_library(springbok_design INTERFACE)
target_link_libraries(springbok_design INTERFACE springbok_bo springbok_objective)
