# Installed like a Debian service (GNUInstallDirs; with CMAKE_INSTALL_PREFIX=/usr, as the package is
# built, the configuration goes to /etc):
#   bin/rhposd, bin/rhpos
#   /etc/rhpos/rhposd.yaml                      the paper rig's configuration, a conffile to edit
#   lib/systemd/system/rhposd.service           generated from systemd/rhposd.service.in
#   lib/sysusers.d/rhpos.conf                   the system user rhpos (in dialout)
#   share/doc/rhpos/                            README, docs/*.md, rhpos.dbc, modbus-registers.csv,
#                                               copyright, examples/ (configuration, udev rule,
#                                               unit drop-ins for devices and network)
# The binaries' install rules are in daemon/ and tools/.

set(RHPOS_CONFIG_FILE "${CMAKE_INSTALL_FULL_SYSCONFDIR}/rhpos/rhposd.yaml")
set(RHPOSD_PATH "${CMAKE_INSTALL_FULL_BINDIR}/rhposd")
set(RHPOS_DOC_DIR "${CMAKE_INSTALL_FULL_DOCDIR}")
set(RHPOS_SYSTEMD_UNIT_DIR "lib/systemd/system" CACHE STRING
    "systemd unit folder, relative to the prefix or absolute")
set(RHPOS_SYSUSERS_DIR "lib/sysusers.d" CACHE STRING "sysusers.d folder, relative to the prefix or absolute")

configure_file(${PROJECT_SOURCE_DIR}/systemd/rhposd.service.in ${PROJECT_BINARY_DIR}/systemd/rhposd.service @ONLY)

install(FILES ${PROJECT_BINARY_DIR}/systemd/rhposd.service DESTINATION ${RHPOS_SYSTEMD_UNIT_DIR} COMPONENT runtime)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/rhpos.sysusers DESTINATION ${RHPOS_SYSUSERS_DIR} RENAME rhpos.conf
        COMPONENT runtime)
install(FILES ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/rhpos
        RENAME rhposd.yaml COMPONENT runtime)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/packaging/copyright
        DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT runtime)
file(GLOB rhpos_doc_pages CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${rhpos_doc_pages} ${PROJECT_SOURCE_DIR}/docs/rhpos.dbc ${PROJECT_SOURCE_DIR}/docs/modbus-registers.csv
        DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs COMPONENT runtime)
install(FILES ${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml ${PROJECT_SOURCE_DIR}/systemd/99-rhpos-ins.rules
              ${PROJECT_SOURCE_DIR}/systemd/rhposd-devices.conf ${PROJECT_SOURCE_DIR}/systemd/rhposd-network.conf
        DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples COMPONENT runtime)

include(cmake/package.cmake)
