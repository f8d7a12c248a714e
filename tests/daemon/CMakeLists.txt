# Label tsan: the tests tools/test-sanitizers runs under ThreadSanitizer (the queues, the seqlock, the
# status socket's threads, the pipeline's threads in-process, and rhposd under signals as a child).
rhpos_add_test(daemon_spsc_queue_test SOURCES spsc_queue_test.cpp LIBS rhpos_daemon_runtime LABELS daemon tsan)
rhpos_add_test(daemon_seqlock_test SOURCES seqlock_test.cpp LIBS rhpos_daemon_runtime LABELS daemon tsan)
rhpos_add_test(daemon_realtime_test SOURCES realtime_test.cpp LIBS rhpos_daemon_runtime LABELS daemon)
rhpos_add_test(daemon_status_test SOURCES status_test.cpp LIBS rhpos_daemon_runtime LABELS daemon tsan)
# The malloc hook interposes glibc's allocator; the sanitizers interpose it too, so it is left out there.
if(NOT RHPOS_SANITIZE AND NOT RHPOS_TSAN)
  rhpos_add_test(daemon_alloc_queue_test SOURCES alloc_queue_test.cpp malloc_hook.cpp LIBS rhpos_daemon_runtime LABELS daemon)
  # The whole pipeline against the live simulator (runs the rhpos tool as a child).
  rhpos_add_test(daemon_pipeline_alloc_test SOURCES pipeline_alloc_test.cpp malloc_hook.cpp LIBS rhpos_daemon LABELS daemon)
  add_dependencies(daemon_pipeline_alloc_test rhpos)
else()
  # The same pipeline run without the hook: under TSan it checks the data-path threads in-process.
  rhpos_add_test(daemon_pipeline_threads_test SOURCES pipeline_alloc_test.cpp LIBS rhpos_daemon LABELS daemon tsan)
  target_compile_definitions(daemon_pipeline_threads_test PRIVATE RHPOS_WITHOUT_MALLOC_HOOK)
  add_dependencies(daemon_pipeline_threads_test rhpos)
  set_tests_properties(daemon_pipeline_threads_test PROPERTIES RUN_SERIAL TRUE)
endif()

# End to end: simulator live -> rhposd -> pymodbus (Debian python3-pymodbus, so the system python).
add_test(NAME daemon_e2e_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/e2e_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml
                 --node-modules ${RHPOS_TEST_CACHE_DIR}/npm/node_modules)
# Serial: the simulator must keep real time; starved of CPU it sends late bursts, and the INS
# (stamped on arrival) then disagrees with the LiDAR (stamped by device time) by the delay.
# Not under TSan: the instrumented simulator plays at 0.1x real time there, so no fix passes the
# timing gates; the pipeline's threads are covered in-process by daemon_pipeline_threads_test.
set_tests_properties(daemon_e2e_test PROPERTIES TIMEOUT 180 LABELS "daemon;e2e" RUN_SERIAL TRUE)
rhpos_tier(daemon_e2e_test)

# SIGHUP reloads (a broken file refused, a log level applied, a port change restarting), SIGINT stops.
add_test(NAME daemon_signals_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/signals_test.py --rhposd $<TARGET_FILE:rhposd>
                 --rhpos $<TARGET_FILE:rhpos> --config ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml)
set_tests_properties(daemon_signals_test PROPERTIES TIMEOUT 120 LABELS "daemon;tsan")
rhpos_tier(daemon_signals_test)

# The black box on its own, single-threaded: the folders it writes, the ring's bounds, a full disk.
rhpos_add_test(daemon_black_box_test SOURCES black_box_test.cpp LIBS rhpos_daemon LABELS daemon)
