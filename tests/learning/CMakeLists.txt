# Tests of learning/ (nn, ppo, later distill, env, export).
