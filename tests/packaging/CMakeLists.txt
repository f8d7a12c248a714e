# The amd64 package installed into a fresh Debian 12 root (tests/packaging/install_test.sh): needs root
# and the root tarball tools/install-deps makes with debootstrap. Native builds for /usr only (the
# package's paths: tools/test and tools/package configure so).
if(NOT CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  message(STATUS "package_install_test: not added, CMAKE_INSTALL_PREFIX is ${CMAKE_INSTALL_PREFIX}, the package installs to /usr")
elseif(NOT CMAKE_CROSSCOMPILING AND NOT RHPOS_SANITIZE AND NOT RHPOS_TSAN)
  add_test(NAME package_install_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR}
                   ${RHPOS_TEST_CACHE_DIR}/debootstrap/bookworm-amd64.tar ${RHPOSD_PATH} ${RHPOS_CONFIG_FILE}
                   ${CMAKE_INSTALL_PREFIX}/${RHPOS_SYSTEMD_UNIT_DIR})
  set_tests_properties(package_install_test PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE
                       PASS_REGULAR_EXPRESSION "INSTALL-TEST: PASS" FAIL_REGULAR_EXPRESSION "INSTALL-TEST: FAIL")
  rhpos_tier(package_install_test)
endif()
