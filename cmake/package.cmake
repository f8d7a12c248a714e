# The Debian package (CPack DEB): `tools/package` configures with -DCMAKE_INSTALL_PREFIX=/usr and runs
# cpack, for amd64 natively and for arm64 with cmake/toolchain-arm64.cmake.
# Version: PROJECT_VERSION, then +git<commits>.<hash> from git (a Debian version that grows with
# every commit), so two builds of different commits never carry the same version.
set(RHPOS_DEB_VERSION "${PROJECT_VERSION}")
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} -C ${PROJECT_SOURCE_DIR} rev-list --count HEAD
                  OUTPUT_VARIABLE rhpos_commits OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rc1)
  execute_process(COMMAND ${GIT_EXECUTABLE} -C ${PROJECT_SOURCE_DIR} rev-parse --short=7 HEAD
                  OUTPUT_VARIABLE rhpos_hash OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rc2)
  if(rc1 EQUAL 0 AND rc2 EQUAL 0)
    set(RHPOS_DEB_VERSION "${PROJECT_VERSION}+git${rhpos_commits}.${rhpos_hash}")
  endif()
endif()

if(NOT RHPOS_DEB_ARCH)
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
    set(RHPOS_DEB_ARCH arm64)
  elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
    set(RHPOS_DEB_ARCH amd64)
  else()
    set(RHPOS_DEB_ARCH ${CMAKE_SYSTEM_PROCESSOR})
  endif()
endif()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME rhpos)
set(CPACK_PACKAGE_VERSION "${RHPOS_DEB_VERSION}")
set(CPACK_PACKAGE_VENDOR "rhpos")
set(CPACK_PACKAGE_CONTACT "rhpos maintainers <rhpos@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "positioning daemon for boom-type roadheaders (LiDAR sphere target + INS)")
set(CPACK_PACKAGE_DESCRIPTION "rhposd finds a surveyed sphere target in the point clouds of three 16-line
LiDARs, fuses the fixes with a strapdown INS in an error-state Kalman filter, and publishes the
pose of a point on the machine over Modbus TCP/RTU and CAN. The rhpos tool decodes captures,
simulates, records, replays and evaluates runs.")
# The prefix the unit file and the paths were generated with (tools/package configures /usr).
set(CPACK_PACKAGING_INSTALL_PREFIX "${CMAKE_INSTALL_PREFIX}")
set(CPACK_STRIP_FILES TRUE)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE ${RHPOS_DEB_ARCH})
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# The Debian 12 libraries the binaries link (the same names on amd64 and arm64), and the font the
# plots of the rhpos tool are set in: cairo finds it through fontconfig as "sans-serif"
# (fontconfig-config accepts one of several fonts; naming it keeps the plots the same everywhere).
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "libc6 (>= 2.36), libstdc++6 (>= 12), libgcc-s1 (>= 3.0), libyaml-cpp0.7 (>= 0.7.0), libspdlog1.10 (>= 1:1.10.0), libfmt9 (>= 9.1.0), libmodbus5 (>= 3.1.6), libsystemd0, libcairo2 (>= 1.16.0), fonts-dejavu-core")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/packaging/conffiles ${PROJECT_SOURCE_DIR}/packaging/postinst
    ${PROJECT_SOURCE_DIR}/packaging/prerm ${PROJECT_SOURCE_DIR}/packaging/postrm)
include(CPack)
