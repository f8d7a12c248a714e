# Trust boundaries on the running daemon: simulator live -> forwarder and spoofer -> rhposd -> pymodbus.
add_test(NAME security_lidar_sources_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/lidar_sources_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml)
set_tests_properties(security_lidar_sources_test PROPERTIES TIMEOUT 300 RUN_SERIAL ON)
rhpos_tier(security_lidar_sources_test)
