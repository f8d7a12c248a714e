# Fault tests on the running daemon: simulator live -> fault injectors -> rhposd -> pymodbus
# (Debian python3-pymodbus, so the system python). Each group shares one simulator run.
foreach(group lidar ins_io ins_loss)
  add_test(NAME faults_${group}_test
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/faults_test.py --rhposd $<TARGET_FILE:rhposd>
                   --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml
                   --faults ${group})
  set_tests_properties(faults_${group}_test PROPERTIES TIMEOUT 300 LABELS faults RUN_SERIAL ON)
  rhpos_tier(faults_${group}_test)
endforeach()

# A short soak (tools/soak runs the long one): memory, counters and packet accounting over 75 s.
add_test(NAME soak_short_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/soak.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml
                 --minutes 1.25)
set_tests_properties(soak_short_test PROPERTIES TIMEOUT 300 LABELS soak RUN_SERIAL ON)
rhpos_tier(soak_short_test)
