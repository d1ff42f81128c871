# Tests of tools/ (the subcommands behind the springbok program).
springbok_add_test(train_eval_test train_eval_test.cc springbok_tools)
target_compile_definitions(train_eval_test PRIVATE
  SPRINGBOK_FLAT_TEACHER="${PROJECT_SOURCE_DIR}/policies/flat_teacher.bin"
  SPRINGBOK_TEST_URDF="${PROJECT_SOURCE_DIR}/tests/data/anymal_c.urdf")
springbok_add_test(throughput_test throughput_test.cc springbok_tools)
