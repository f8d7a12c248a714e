# Everything that touches a device or a wire; one library per subfolder.
foreach(sub lidar ins modbus can)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
