# Evaluation of a recorded run against its truth: perception figures (both modes) for rhpos evaluate.
add_library(rhpos_evaluate STATIC perception_evaluation.cpp)
target_link_libraries(rhpos_evaluate PUBLIC rhpos_perception rhpos_lidar rhpos_ins rhpos_simulator rhpos_config
                                            rhpos_fusion Eigen3::Eigen)

# Stand-alone perception evaluation of a run folder (the same function rhpos evaluate calls).
add_executable(rhpos-perception-eval perception_eval_main.cpp)
target_link_libraries(rhpos-perception-eval PRIVATE rhpos_evaluate)
