# The command line of rhpos and rhposd as a user meets it: the option tables' parsing, help and
# progress in-process (cli_options_test), and the programs themselves (cli_help_test: every
# subcommand's help and errors; cli_run_test: a short simulated run through simulate, replay and
# evaluate, their progress, "wrote" lines and the replay columns against docs/formats.md).
rhpos_add_test(cli_options_test SOURCES options_test.cpp LIBS rhpos_cli)
if(TARGET rhpos)
  rhpos_add_test(cli_help_test SOURCES help_test.cpp tool_run.cpp LIBS)
  add_dependencies(cli_help_test rhpos rhposd)
  rhpos_add_test(cli_run_test SOURCES run_test.cpp tool_run.cpp LIBS)
  add_dependencies(cli_run_test rhpos)
endif()
# README's first command as a user runs it (tools/demo), for 12 s of the simulated roadheader.
add_test(NAME tools_demo_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/demo_test.py --source ${PROJECT_SOURCE_DIR}
                 --build ${PROJECT_BINARY_DIR})
set_tests_properties(tools_demo_test PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
rhpos_tier(tools_demo_test)
