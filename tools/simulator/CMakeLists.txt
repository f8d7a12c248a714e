# The simulated roadheader: tunnel world, ray-cast LiDAR units, INS with its error model, scenarios,
# and the recorded-run writer; also truth.csv reading and the rings-on-target closed form.
set(RHPOS_SIMULATOR_SOURCES
  ins_sim.cpp
  inspect.cpp
  lidar_sim.cpp
  random_world.cpp
  run.cpp
  scenario.cpp
  target_geometry.cpp
  trajectory.cpp
  truth.cpp
  world.cpp)
add_library(rhpos_simulator STATIC ${RHPOS_SIMULATOR_SOURCES})
target_link_libraries(rhpos_simulator PUBLIC rhpos_config rhpos_fusion rhpos_lidar rhpos_ins rhpos_plot Eigen3::Eigen)
target_compile_definitions(rhpos_simulator PRIVATE RHPOS_VERSION="${PROJECT_VERSION}")
target_compile_definitions(rhpos_simulator PRIVATE
  RHPOS_DEFAULT_RIG="${PROJECT_SOURCE_DIR}/config/ebz200s-paper-rig.yaml")
