# The command line of rhpos and rhposd: the option tables' parsing, help and progress in-process.
rhpos_add_test(cli_options_test SOURCES options_test.cpp LIBS rhpos_cli)
