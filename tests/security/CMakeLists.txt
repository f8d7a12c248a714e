# Trust boundaries on the running daemon: simulator live -> INS relay injecting well-formed absurd
# sentences -> rhposd -> pymodbus (Debian python3-pymodbus, so the system python).
add_test(NAME security_ins_plausibility_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/ins_plausibility_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml)
set_tests_properties(security_ins_plausibility_test PROPERTIES TIMEOUT 180 RUN_SERIAL ON)
rhpos_tier(security_ins_plausibility_test)
