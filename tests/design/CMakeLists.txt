# Tests of design/ (GP, acquisition, BayesOpt, test functions, external objectives, the optimize
# command).
springbok_add_test(sobol_test sobol_test.cc springbok_bo)
springbok_add_test(gp_test gp_test.cc springbok_bo)
springbok_add_test(acquisition_test acquisition_test.cc springbok_bo)
springbok_add_test(test_functions_test test_functions_test.cc springbok_bo)
springbok_add_test(bayes_opt_test bayes_opt_test.cc springbok_bo)
springbok_add_test(objective_command_test objective_command_test.cc springbok_bo)
springbok_add_test(optimize_command_test optimize_command_test.cc springbok_tools)
springbok_add_test(objective_test objective_test.cc springbok_objective)
