# Peers that try to stall the running daemon: idle Modbus clients holding every slot, a trickling
# status client, a Modbus write flood (Debian python3-pymodbus, so the system python).
add_test(NAME security_no_stall_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/no_stall_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml)
# Serial: the simulator must keep real time (see daemon_e2e_test).
set_tests_properties(security_no_stall_test PROPERTIES TIMEOUT 180 LABELS security RUN_SERIAL TRUE)
rhpos_tier(security_no_stall_test)
# Trust boundaries on the running daemon: simulator live -> forwarder and spoofer -> rhposd -> pymodbus.
add_test(NAME security_lidar_sources_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/lidar_sources_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml)
set_tests_properties(security_lidar_sources_test PROPERTIES TIMEOUT 300 LABELS security RUN_SERIAL ON)
rhpos_tier(security_lidar_sources_test)
# The configuration as a trust boundary, on the running daemon: half-written, oversized and
# endpoint-moving reloads refused, SIGHUP at start-up (tests/faults' helpers: the system python).
add_test(NAME security_config_reload_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/config_reload_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml)
# Serial: the simulator must keep real time (as daemon_e2e_test).
set_tests_properties(security_config_reload_test PROPERTIES TIMEOUT 240 LABELS "security" RUN_SERIAL TRUE)
rhpos_tier(security_config_reload_test)
# Trust boundaries on the running daemon: simulator live -> INS relay injecting well-formed absurd
# sentences -> rhposd -> pymodbus (Debian python3-pymodbus, so the system python).
add_test(NAME security_ins_plausibility_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/ins_plausibility_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml)
set_tests_properties(security_ins_plausibility_test PROPERTIES TIMEOUT 180 LABELS security RUN_SERIAL ON)
rhpos_tier(security_ins_plausibility_test)
