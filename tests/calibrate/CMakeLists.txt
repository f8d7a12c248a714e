# rhpos calibrate: the adjustment, STATIONS.csv and the rig fragment (unit), and whole simulated
# commissioning runs over 20 seeds with a drive on the result (slow).
rhpos_add_test(calibrate_adjustment_test SOURCES adjustment_test.cpp LIBS rhpos_calibrate)
rhpos_add_test(calibrate_commissioning_test SOURCES commissioning_test.cpp LIBS rhpos_calibrate rhpos_replay rhpos_simulator)
# Twenty commissioning runs one after another: about 400 s on an idle core of the 2-core CI
# machine, over 600 s when it shares the machine with the other slow tests (seen 2026-12-25).
set_tests_properties(calibrate_commissioning_test PROPERTIES TIMEOUT 1500)
