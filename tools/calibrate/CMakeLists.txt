# rhpos calibrate: the rig's mounting from a commissioning run (docs/commissioning.md): the stations
# and the run read through the daemon's extraction, the adjustment, and its report.
add_library(rhpos_calibrate STATIC calibration_report.cpp commissioning_run.cpp rig_adjustment.cpp)
target_link_libraries(rhpos_calibrate PUBLIC rhpos_config rhpos_perception rhpos_perception_stage rhpos_lidar rhpos_ins
                                             rhpos_fusion rhpos_plot Eigen3::Eigen)
