#pragma once
/// The edge between the configuration file and the pipeline: the one place the localizer's and the
/// perception stage's parameter structs are filled from a validated Config.

#include "config/config.hpp"
#include "fusion/localizer/localizer_params.hpp"
#include "perception/stage/perception_stage_params.hpp"

namespace rhpos::config {

fusion::LocalizerParams localizer_params(const Config& config);
perception::PerceptionStageParams perception_stage_params(const Config& config);
fusion::PublicationParams publication_params(const Config& config);

}  // namespace rhpos::config
