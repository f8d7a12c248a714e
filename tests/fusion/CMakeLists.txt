rhpos_add_test(frames_test SOURCES frames_test.cpp LIBS rhpos_fusion)
rhpos_add_test(guidance_alignment_test SOURCES guidance_alignment_test.cpp LIBS rhpos_guidance)
rhpos_add_test(guidance_head_test SOURCES guidance_head_test.cpp LIBS rhpos_guidance)
rhpos_add_test(position_eskf_test SOURCES position_eskf_test.cpp LIBS rhpos_fusion)
rhpos_add_test(ins_error_eskf_test SOURCES ins_error_eskf_test.cpp LIBS rhpos_fusion)
rhpos_add_test(fusion_target_pair_test SOURCES target_pair_test.cpp LIBS rhpos_fusion)
rhpos_add_test(localizer_test SOURCES localizer_test.cpp LIBS rhpos_config rhpos_localizer)
rhpos_add_test(sensor_clock_test SOURCES sensor_clock_test.cpp LIBS rhpos_fusion)
rhpos_add_test(ins_plausibility_test SOURCES ins_plausibility_test.cpp LIBS rhpos_fusion)
rhpos_add_test(navigation_filter_test SOURCES navigation_filter_test.cpp LIBS rhpos_fusion)
rhpos_add_test(fusion_target_watch_test SOURCES target_watch_test.cpp LIBS rhpos_localizer)
rhpos_add_test(fusion_target_watch_run_test SOURCES target_watch_run_test.cpp LIBS rhpos_replay rhpos_simulator)

if(RHPOS_BENCHMARKS)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_executable(fusion_benchmark eskf_benchmark.cpp)
    target_link_libraries(fusion_benchmark PRIVATE rhpos_fusion benchmark::benchmark)
  endif()
endif()

# The paper's Table 1 on the simulated S-curve, every fusion mode (about 40 s).
if(TARGET rhpos_replay AND TARGET rhpos_simulator)
  rhpos_add_test(fusion_table1_test SOURCES table1_test.cpp LIBS rhpos_replay rhpos_simulator)
  # Strapdown over device time against receive time on a vibrating, jittery run (about 60 s).
  rhpos_add_test(fusion_imu_time_test SOURCES imu_time_test.cpp LIBS rhpos_replay rhpos_simulator)
endif()

# rhpos evaluate on a replay (files edited by hand change the figures) and rhpos sweep (a few seconds each).
if(TARGET rhpos_replay AND TARGET rhpos_simulator)
  rhpos_add_test(replay_evaluation_test SOURCES evaluation_test.cpp LIBS rhpos_replay rhpos_simulator)
  rhpos_add_test(replay_sweep_test SOURCES sweep_test.cpp LIBS rhpos_replay rhpos_simulator)
endif()
# INS plausibility through the replay: absurd sentences injected into a simulated s-curve's ins.log.
if(TARGET rhpos_replay AND TARGET rhpos_simulator)
  rhpos_add_test(ins_plausibility_replay_test SOURCES ins_plausibility_replay_test.cpp
                 LIBS rhpos_replay rhpos_simulator rhpos_ins)
endif()
# Guidance on the simulated curved roadway against its truth (about a minute a seed).
if(TARGET rhpos_replay AND TARGET rhpos_simulator)
  rhpos_add_test(guidance_run_test SOURCES guidance_run_test.cpp LIBS rhpos_replay rhpos_simulator)
endif()
if(TARGET rhpos_replay)
  rhpos_add_test(random_sweep_test SOURCES random_sweep_test.cpp LIBS rhpos_replay rhpos_simulator)
endif()
rhpos_add_test(fusion_publication_test SOURCES publication_test.cpp LIBS rhpos_localizer)
