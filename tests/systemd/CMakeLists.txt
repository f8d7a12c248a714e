rhpos_add_test(systemd_unit_test SOURCES unit_test.cpp LABELS "systemd;unit")
target_compile_definitions(systemd_unit_test PRIVATE RHPOSD_INSTALL_PATH="${RHPOSD_PATH}"
                                                     RHPOS_INSTALL_CONFIG="${RHPOS_CONFIG_FILE}")
