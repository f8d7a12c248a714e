# Cross-building for Debian 12 arm64 on amd64 with Debian's own cross toolchain and multiarch
# libraries (tools/install-deps: crossbuild-essential-arm64, the :arm64 -dev packages, qemu-user).
# The tests run under qemu-user (CMAKE_CROSSCOMPILING_EMULATOR): `ctest` works as on the host.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

# Debian's libyaml-cpp-dev cannot be installed for two architectures at once; install-deps unpacks
# the arm64 one into the test cache, searched before the system.
if(NOT RHPOS_TEST_CACHE_DIR)
  if(DEFINED ENV{RHPOS_TEST_CACHE})
    set(RHPOS_TEST_CACHE_DIR "$ENV{RHPOS_TEST_CACHE}")
  else()
    set(RHPOS_TEST_CACHE_DIR /var/cache/rhpos-test)
  endif()
endif()
set(yaml-cpp_DIR "${RHPOS_TEST_CACHE_DIR}/arm64-yaml-cpp/usr/lib/aarch64-linux-gnu/cmake/yaml-cpp" CACHE PATH "")

# Multiarch: arm64 libraries in /usr/lib/aarch64-linux-gnu, headers shared in /usr/include.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/aarch64-linux-gnu/pkgconfig:/usr/share/pkgconfig")

find_program(RHPOS_QEMU_AARCH64 qemu-aarch64)
if(RHPOS_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${RHPOS_QEMU_AARCH64};-L;/usr/aarch64-linux-gnu")
endif()
