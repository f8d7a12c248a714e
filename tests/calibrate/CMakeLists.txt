# rhpos calibrate: the adjustment, STATIONS.csv and the rig fragment (unit), and whole simulated
# commissioning runs over 20 seeds with a drive on the result (slow).
rhpos_add_test(calibrate_adjustment_test SOURCES adjustment_test.cpp LIBS rhpos_calibrate)
rhpos_add_test(calibrate_commissioning_test SOURCES commissioning_test.cpp LIBS rhpos_calibrate rhpos_replay rhpos_simulator)
