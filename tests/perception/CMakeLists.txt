# The analytic scene shared by the perception tests and the extraction benchmark.
add_library(rhpos_perception_testing STATIC synthetic_rig.cpp)
target_link_libraries(rhpos_perception_testing PUBLIC rhpos_perception rhpos_fusion Eigen3::Eigen)

rhpos_add_test(perception_fit_test SOURCES sphere_fit_test.cpp clustering_test.cpp
               LIBS rhpos_perception rhpos_perception_testing)
rhpos_add_test(perception_extraction_test SOURCES extraction_test.cpp tracker_test.cpp
               LIBS rhpos_perception rhpos_perception_testing)
rhpos_add_test(perception_rig_health_test SOURCES rig_health_test.cpp
               LIBS rhpos_perception_stage rhpos_perception_testing)
rhpos_add_test(perception_stage_test SOURCES perception_stage_test.cpp
               LIBS rhpos_perception_stage rhpos_perception_testing)

if(RHPOS_BENCHMARKS)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_executable(perception_benchmark extraction_benchmark.cpp)
    target_link_libraries(perception_benchmark PRIVATE rhpos_perception rhpos_perception_testing benchmark::benchmark)

    # Optional: PCL's RANSAC sphere on the same gated clouds (Debian libpcl-dev; not in CI).
    # PCL's config prints a status line per library it finds, QUIET or not: keep configure quiet.
    block(PROPAGATE PCL_FOUND PCL_INCLUDE_DIRS)
      set(CMAKE_MESSAGE_LOG_LEVEL NOTICE)
      find_package(PCL QUIET COMPONENTS common sample_consensus segmentation)
    endblock()
    if(PCL_FOUND AND TARGET pcl_segmentation)
      add_executable(perception_pcl_benchmark pcl_comparison_benchmark.cpp)
      # SYSTEM: PCL's headers do not build warning-free under -Wall -Wextra -Wpedantic -Werror.
      target_include_directories(perception_pcl_benchmark SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
      target_link_libraries(perception_pcl_benchmark PRIVATE rhpos_perception rhpos_perception_testing
                            pcl_common pcl_sample_consensus pcl_segmentation benchmark::benchmark)
    endif()
  endif()
endif()

# Every simulator scenario through the replay and its evaluation (both perception modes).
if(TARGET rhpos_replay AND TARGET rhpos_simulator)
  rhpos_add_test(perception_scenario_test SOURCES scenario_test.cpp LIBS rhpos_replay rhpos_simulator)
  # A unit knocked during the s-curve: flagged, left out, the pose kept (three 100 s replays, about a minute).
  rhpos_add_test(perception_rig_health_run_test SOURCES rig_health_run_test.cpp LIBS rhpos_replay rhpos_simulator)
endif()
