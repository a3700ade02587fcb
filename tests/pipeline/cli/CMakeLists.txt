# cli_common.cc's option plumbing and reports: a gtest binary.
cotreg_add_tests(cli_tests
  SOURCES cli_common_test.cc
  LIBS cotreg_cli)

# CLI tests: scripts that run the `cotreg` executable on real data.
# Their time limit; an instrumented build (scripts/coverage.sh) runs the matching ~200x slower.
set(COTREG_CLI_TEST_TIMEOUT 300 CACHE STRING "Time limit (s) of the CLI tests")
add_test(NAME Cli.RegisterRunsTheModelFilesStoredRotationSearch
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/stored_rotation_search_test.sh $<TARGET_FILE:cotreg> ${CMAKE_SOURCE_DIR}
                 ${COTREG_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR}/stored_rotation_search)
set_tests_properties(Cli.RegisterRunsTheModelFilesStoredRotationSearch PROPERTIES TIMEOUT ${COTREG_CLI_TEST_TIMEOUT})
add_test(NAME Cli.BadInputFailsWithAnErrorNamingTheFile
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_test.sh $<TARGET_FILE:cotreg> ${CMAKE_SOURCE_DIR}
                 ${COTREG_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR}/bad_input)
set_tests_properties(Cli.BadInputFailsWithAnErrorNamingTheFile PROPERTIES TIMEOUT 120)
add_test(NAME Cli.EverySubcommandRunsAndReadsTheFilesTheOthersWrite
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/workflow_test.sh $<TARGET_FILE:cotreg> ${CMAKE_SOURCE_DIR}
                 ${COTREG_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR}/workflow)
set_tests_properties(Cli.EverySubcommandRunsAndReadsTheFilesTheOthersWrite PROPERTIES TIMEOUT ${COTREG_CLI_TEST_TIMEOUT})
