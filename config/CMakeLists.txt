add_library(rhpos_config STATIC loader.cpp localizer_params.cpp schema.cpp logging.cpp net_address.cpp rig_fragment.cpp)
target_link_libraries(rhpos_config PUBLIC rhpos_fusion rhpos_guidance yaml-cpp spdlog::spdlog Eigen3::Eigen nlohmann_json::nlohmann_json)
