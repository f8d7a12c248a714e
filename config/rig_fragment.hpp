#pragma once
/// The rig's mounting as a YAML fragment of the configuration: `lidar.units[]` with `name`,
/// `position_m` and `rotation_deg`, and `ins.rotation_deg`. `rhpos calibrate` writes it (each value
/// with its 1-sigma in a comment) for an engineer to paste into rhposd.yaml; a simulated commissioning
/// run writes the rig it simulated in the same form (rig-truth.yaml).

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "config/config.hpp"

namespace rhpos::config {

struct RigFragment {
  struct Unit {
    std::string name;
    Extrinsics extrinsics;
    /// 1-sigma of x, y, z (m) and of yaw, pitch, roll (degree), written as a comment when set.
    std::optional<std::array<double, 6>> sigma;
  };
  std::vector<Unit> units;
  std::optional<RotationDeg> ins_rotation_deg;
  std::optional<std::array<double, 3>> ins_sigma_deg;
  std::string ins_comment;  ///< appended to the INS line's comment (e.g. what was held)
};

/// The fragment as YAML, `header` (lines without '#') as a comment block above it.
std::string format_rig_fragment(const RigFragment& fragment, const std::string& header = "");

/// Reads a fragment (the file at most 64 kB); false with `error` naming the file, the key and what
/// was expected. Keys other than the fragment's are refused, so a misspelt one is not ignored.
bool load_rig_fragment(const std::string& path, RigFragment& out, std::string& error);

/// The configuration with the fragment's mountings: units by name (every fragment unit must be
/// configured), and the INS rotation when the fragment has it. False with `error` naming a unit
/// the configuration does not have.
bool apply_rig_fragment(const RigFragment& fragment, Config& config, std::string& error);

}  // namespace rhpos::config
