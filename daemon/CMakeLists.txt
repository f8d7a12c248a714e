# rhpos_daemon_runtime: the mechanics every pipeline thread uses (queues, pose seqlock, real-time
# options, signals, systemd notify, heartbeats, health and its status socket); depends on config only.
add_library(rhpos_daemon_runtime STATIC
  alloc_probe.cpp health.cpp notify.cpp realtime.cpp signals.cpp status_socket.cpp)
target_link_libraries(rhpos_daemon_runtime PUBLIC rhpos_config Threads::Threads PkgConfig::SYSTEMD)

# rhpos_daemon: the pipeline wiring the drivers, perception, fusion and outputs into threads.
file(GLOB RHPOS_DAEMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(f main.cpp alloc_probe.cpp health.cpp notify.cpp realtime.cpp signals.cpp status_socket.cpp)
  list(REMOVE_ITEM RHPOS_DAEMON_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${f})
endforeach()
if(RHPOS_DAEMON_SOURCES)
  add_library(rhpos_daemon STATIC ${RHPOS_DAEMON_SOURCES})
  target_link_libraries(rhpos_daemon PUBLIC rhpos_daemon_runtime)
  foreach(lib rhpos_fusion rhpos_perception rhpos_lidar rhpos_ins rhpos_modbus rhpos_can rhpos_pipeline)
    if(TARGET ${lib})
      target_link_libraries(rhpos_daemon PUBLIC ${lib})
    endif()
  endforeach()
endif()

add_executable(rhposd main.cpp)
target_link_libraries(rhposd PRIVATE rhpos_config rhpos_daemon_runtime rhpos_version rhpos_cli)
if(TARGET rhpos_daemon)
  target_link_libraries(rhposd PRIVATE rhpos_daemon)
endif()
install(TARGETS rhposd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)

# The rhpos tool's status, record and bench-latency subcommands use the daemon's code; tools/ is
# configured before daemon/, so the link is added from here.
if(TARGET rhpos)
  target_link_libraries(rhpos PRIVATE rhpos_daemon_runtime)
  target_link_libraries(rhpos PRIVATE rhpos_version)
  if(TARGET rhpos_daemon)
    target_link_libraries(rhpos PRIVATE rhpos_daemon)
  endif()
endif()
