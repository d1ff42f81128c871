# Tests of design/ (GP, acquisition, BayesOpt, test functions).
