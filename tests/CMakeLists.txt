# Test helpers: seeded random states, and a global operator new that counts allocations.
add_library(springbok_test_support STATIC support/random_state.cc)
target_link_libraries(springbok_test_support PUBLIC springbok_engine)
add_library(springbok_alloc_counter STATIC support/alloc_counter.cc)

# The reference URDF (ANYbotics, BSD-3, tests/data/anymal_c.LICENSE) read by the cross-checks.
set(SPRINGBOK_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

# springbok_add_test(<name> <source> [libraries...]): one GoogleTest executable per source file.
function(springbok_add_test name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} springbok_test_support GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    SPRINGBOK_TEST_DATA_DIR="${SPRINGBOK_TEST_DATA_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(terrains)
add_subdirectory(engine)
add_subdirectory(robots)
add_subdirectory(learning)
add_subdirectory(design)
add_subdirectory(tools)
