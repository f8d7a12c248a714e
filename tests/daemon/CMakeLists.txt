rhpos_add_test(daemon_spsc_queue_test SOURCES spsc_queue_test.cpp LIBS rhpos_daemon_runtime LABELS daemon)
rhpos_add_test(daemon_seqlock_test SOURCES seqlock_test.cpp LIBS rhpos_daemon_runtime LABELS daemon)
rhpos_add_test(daemon_realtime_test SOURCES realtime_test.cpp LIBS rhpos_daemon_runtime LABELS daemon)
rhpos_add_test(daemon_status_test SOURCES status_test.cpp LIBS rhpos_daemon_runtime LABELS daemon)
# The malloc hook interposes glibc's allocator; the sanitizers interpose it too, so it is left out there.
if(NOT RHPOS_SANITIZE AND NOT RHPOS_TSAN)
  rhpos_add_test(daemon_alloc_queue_test SOURCES alloc_queue_test.cpp malloc_hook.cpp LIBS rhpos_daemon_runtime LABELS daemon)
endif()
