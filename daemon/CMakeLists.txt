# rhpos_daemon_runtime: the mechanics every pipeline thread uses (queues, pose seqlock, real-time
# options, signals, systemd notify, heartbeats, health and its status socket); depends on config only.
add_library(rhpos_daemon_runtime STATIC
  alloc_probe.cpp health.cpp notify.cpp realtime.cpp signals.cpp status_socket.cpp)
target_link_libraries(rhpos_daemon_runtime PUBLIC rhpos_config Threads::Threads PkgConfig::SYSTEMD)

# rhpos_daemon: the pipeline wiring the drivers, perception, fusion and outputs into threads.
add_library(rhpos_daemon STATIC black_box.cpp config_reloader.cpp daemon.cpp pipeline.cpp)
target_link_libraries(rhpos_daemon PUBLIC rhpos_daemon_runtime rhpos_localizer rhpos_perception_stage rhpos_lidar rhpos_ins
                                          rhpos_modbus rhpos_can rhpos_version)

add_executable(rhposd main.cpp)
target_link_libraries(rhposd PRIVATE rhpos_config rhpos_daemon_runtime rhpos_daemon rhpos_version rhpos_cli)
install(TARGETS rhposd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
