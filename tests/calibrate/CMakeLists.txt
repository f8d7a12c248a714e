# rhpos calibrate: the adjustment, STATIONS.csv and the rig fragment (unit), and whole simulated
# commissioning runs over 20 seeds with a drive on the result (slow).
rhpos_add_test(calibrate_adjustment_test SOURCES adjustment_test.cpp LIBS rhpos_calibrate)
rhpos_add_test(calibrate_commissioning_test SOURCES commissioning_test.cpp LIBS rhpos_calibrate rhpos_replay rhpos_simulator)
# Twenty commissioning runs, on as many threads as there are cores: one after another they took
# about 400 s of an idle core of the 2-core CI machine, over 600 s beside the other slow tests
# (seen 2026-12-25). PROCESSORS tells ctest -j what it occupies.
set_tests_properties(calibrate_commissioning_test PROPERTIES TIMEOUT 1500 PROCESSORS 2)
