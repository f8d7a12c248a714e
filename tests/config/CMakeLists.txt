rhpos_add_test(config_test SOURCES config_test.cpp LIBS rhpos_config)
