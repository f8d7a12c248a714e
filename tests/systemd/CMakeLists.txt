rhpos_add_test(systemd_unit_test SOURCES unit_test.cpp LABELS systemd)
