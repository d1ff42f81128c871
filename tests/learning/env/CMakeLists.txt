# Tests of learning/env (the locomotion task).
springbok_add_test(env_config_test config_test.cc springbok_env)
springbok_add_test(env_ftg_test ftg_test.cc springbok_env)
springbok_add_test(env_leg_ik_test leg_ik_test.cc springbok_env)
springbok_add_test(env_observation_test observation_test.cc springbok_env)
springbok_add_test(env_rewards_test rewards_test.cc springbok_env)
springbok_add_test(env_locomotion_env_test locomotion_env_test.cc springbok_env
                   springbok_alloc_counter)
