rhpos_add_test(simulator_world_test SOURCES world_test.cpp LIBS rhpos_simulator)
rhpos_add_test(simulator_run_test SOURCES run_test.cpp LIBS rhpos_simulator)
rhpos_add_test(plot_test SOURCES plot_test.cpp LIBS rhpos_plot PkgConfig::CAIRO)
rhpos_add_test(simulator_random_test SOURCES random_world_test.cpp LIBS rhpos_simulator)
