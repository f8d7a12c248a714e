find_package(GTest REQUIRED)

# rhpos_add_test(NAME SOURCES a.cpp b.cpp LIBS lib1 lib2 [LABELS l])
# Registers one GoogleTest binary; tests find data through RHPOS_REAL_DATA_DIR (tests/data/real) / RHPOS_TEST_DATA_DIR.
function(rhpos_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    RHPOS_REAL_DATA_DIR="${RHPOS_REAL_DATA_DIR}"
    RHPOS_TEST_DATA_DIR="${RHPOS_TEST_DATA_DIR}"
    RHPOS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RHPOS_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 600)
  if(T_LABELS)
    set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}")
  endif()
endfunction()

foreach(sub config fusion perception lidar ins outputs simulator tools daemon systemd faults)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
# The fuzz targets' corpus and past crashes, replayed without libFuzzer; with RHPOS_FUZZ the top level
# adds tests/fuzz for the libFuzzer binaries instead.
if(NOT RHPOS_FUZZ)
  add_subdirectory(fuzz)
endif()
