# The configuration as a trust boundary, on the running daemon: half-written, oversized and
# endpoint-moving reloads refused, SIGHUP at start-up (tests/faults' helpers: the system python).
add_test(NAME security_config_reload_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/config_reload_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml)
# Serial: the simulator must keep real time (as daemon_e2e_test).
set_tests_properties(security_config_reload_test PROPERTIES TIMEOUT 240 LABELS "security" RUN_SERIAL TRUE)
rhpos_tier(security_config_reload_test)
