cmake_minimum_required(VERSION 3.25)
project(rhpos VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(RHPOS_WERROR "Treat warnings as errors (on in CI)" OFF)
option(RHPOS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RHPOS_TSAN "Build with ThreadSanitizer" OFF)
option(RHPOS_BENCHMARKS "Build the Google Benchmark targets" ON)
option(RHPOS_TESTS "Build the test suite" ON)
option(RHPOS_FUZZ "Build the libFuzzer targets (clang only; tools/fuzz)" OFF)

if(RHPOS_SANITIZE AND RHPOS_TSAN)
  message(FATAL_ERROR "RHPOS_SANITIZE and RHPOS_TSAN cannot be combined; pick one")
endif()

add_compile_options(-Wall -Wextra -Wpedantic)
if(RHPOS_WERROR)
  add_compile_options(-Werror)
endif()
if(RHPOS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(RHPOS_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(RHPOS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RHPOS_FUZZ needs clang (e.g. -DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)

# RHPOS_VERSION from git describe, regenerated at every build (the header changes only with the version).
set(RHPOS_VERSION_HEADER "${PROJECT_BINARY_DIR}/generated/rhpos_version.hpp")
add_custom_target(rhpos_version_header
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${RHPOS_VERSION_HEADER}
          -DFALLBACK=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${RHPOS_VERSION_HEADER}
  COMMENT "" VERBATIM)
add_library(rhpos_version INTERFACE)
target_include_directories(rhpos_version INTERFACE ${PROJECT_BINARY_DIR}/generated)
add_dependencies(rhpos_version rhpos_version_header)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
# One JSON reader and writer for every summary (Debian nlohmann-json3-dev, header-only).
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

# Every library sees headers by their folder: #include "perception/sphere_fit.hpp".
include_directories(${PROJECT_SOURCE_DIR})

# The project's test data; tests/data/real holds the captures from real devices (provenance and
# licences in its README.md).
set(RHPOS_TEST_DATA_DIR "${PROJECT_SOURCE_DIR}/tests/data")
set(RHPOS_REAL_DATA_DIR "${RHPOS_TEST_DATA_DIR}/real")
# What tools/install-deps fetches for the tests before they run (the npm DBC decoder, Debian's kernel
# for the QEMU test, the arm64 yaml-cpp): no test downloads anything.
if(DEFINED ENV{RHPOS_TEST_CACHE})
  set(rhpos_default_cache "$ENV{RHPOS_TEST_CACHE}")
else()
  set(rhpos_default_cache "/var/cache/rhpos-test")
endif()
set(RHPOS_TEST_CACHE_DIR "${rhpos_default_cache}" CACHE PATH "the test cache tools/install-deps fills")
# tools/demo builds the two programs only and turns the warning off; tools/test fills the cache first.
option(RHPOS_WARN_TEST_CACHE "Warn at configure time when the test cache lacks what the tests need" ON)
if(RHPOS_TESTS AND RHPOS_WARN_TEST_CACHE AND NOT CMAKE_CROSSCOMPILING)
  set(rhpos_cache_missing "")
  foreach(item npm/node_modules/candied kernel debootstrap/bookworm-amd64.tar)
    if(NOT EXISTS "${RHPOS_TEST_CACHE_DIR}/${item}")
      list(APPEND rhpos_cache_missing "${item}")
    endif()
  endforeach()
  if(rhpos_cache_missing)
    list(JOIN rhpos_cache_missing ", " rhpos_cache_missing)
    message(WARNING "The test cache ${RHPOS_TEST_CACHE_DIR} has no ${rhpos_cache_missing}: the tests that need "
                    "them will fail. tools/install-deps fills it (tools/test runs it first).")
  endif()
endif()

# Dependency order: config -> fusion, perception (pure) -> drivers -> daemon, tools.
add_subdirectory(config)
add_subdirectory(fusion)
add_subdirectory(perception)
add_subdirectory(drivers)
add_subdirectory(tools)
add_subdirectory(daemon)

include(cmake/install.cmake)

if(RHPOS_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(RHPOS_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# GCC 12 warns "may be used uninitialized" inside libstdc++'s <regex> (std::function in _StateT)
# when built with -fsanitize=address: a false positive of its flow analysis on the instrumented
# code (the same files build clean without ASan), so under ASan the
# warning stays a warning in the files that use <regex>.
if(RHPOS_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  foreach(regex_user "rhpos_replay|tools/replay/evaluation.cpp" "systemd_unit_test|tests/systemd/unit_test.cpp"
                     "plot_test|tests/simulator/plot_test.cpp" "cli_help_test|tests/tools/help_test.cpp"
                     "cli_run_test|tests/tools/run_test.cpp")
    string(REPLACE "|" ";" regex_user "${regex_user}")
    list(GET regex_user 0 regex_target)
    list(GET regex_user 1 regex_source)
    if(TARGET ${regex_target})
      set_source_files_properties(${regex_source} TARGET_DIRECTORY ${regex_target}
                                  PROPERTIES COMPILE_OPTIONS -Wno-error=maybe-uninitialized)
    endif()
  endforeach()
endif()
