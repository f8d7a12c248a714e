#include "config/rig_fragment.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace rhpos::config {

namespace {

std::string num(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

bool read_number(const YAML::Node& n, const std::string& path, double& out, std::string& error) {
  if (!n || !n.IsScalar()) {
    error = path + ": expected a number";
    return false;
  }
  try {
    out = n.as<double>();
  } catch (const YAML::Exception&) {
    error = path + ": found '" + n.Scalar() + "', expected a number";
    return false;
  }
  if (!std::isfinite(out)) {
    error = path + ": found '" + n.Scalar() + "', expected a finite number";
    return false;
  }
  return true;
}

bool only_keys(const YAML::Node& map, const std::string& path, std::initializer_list<const char*> keys,
               std::string& error) {
  if (!map || !map.IsMap()) {
    error = path + ": expected a map";
    return false;
  }
  for (const auto& kv : map) {
    const std::string k = kv.first.Scalar();
    bool known = false;
    for (const char* want : keys) known |= k == want;
    if (!known) {
      error = path + ": unknown key '" + k + "'; expected one of:";
      for (const char* want : keys) error += std::string(" ") + want;
      return false;
    }
  }
  return true;
}

bool read_rotation(const YAML::Node& n, const std::string& path, RotationDeg& out, std::string& error) {
  if (!n) {
    error = path + ": missing; expected {yaw, pitch, roll} in degrees";
    return false;
  }
  if (!only_keys(n, path, {"yaw", "pitch", "roll"}, error)) return false;
  return read_number(n["yaw"], path + ".yaw", out.yaw, error) &&
         read_number(n["pitch"], path + ".pitch", out.pitch, error) &&
         read_number(n["roll"], path + ".roll", out.roll, error);
}

}  // namespace

std::string format_rig_fragment(const RigFragment& f, const std::string& header) {
  std::string s;
  std::istringstream lines(header);
  for (std::string line; std::getline(lines, line);) s += line.empty() ? "#\n" : "# " + line + "\n";
  s += "lidar:\n  units:\n";
  for (const auto& u : f.units) {
    const auto& e = u.extrinsics;
    std::string quoted = "\"";
    for (char c : u.name) quoted += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
    s += "    - name: " + quoted + "\"\n";
    s += "      position_m: [" + num(e.position_m[0], 4) + ", " + num(e.position_m[1], 4) + ", " +
         num(e.position_m[2], 4) + "]";
    if (u.sigma) {
      const auto& g = *u.sigma;
      s += "   # 1-sigma " + num(g[0] * 1e3, 1) + ", " + num(g[1] * 1e3, 1) + ", " + num(g[2] * 1e3, 1) + " mm";
    }
    s += "\n      rotation_deg: {yaw: " + num(e.rotation_deg.yaw, 4) + ", pitch: " + num(e.rotation_deg.pitch, 4) +
         ", roll: " + num(e.rotation_deg.roll, 4) + "}";
    if (u.sigma) {
      const auto& g = *u.sigma;
      s += "   # 1-sigma " + num(g[3], 4) + ", " + num(g[4], 4) + ", " + num(g[5], 4) + " degree";
    }
    s += "\n";
  }
  if (f.ins_rotation_deg) {
    const auto& r = *f.ins_rotation_deg;
    s += "ins:\n  rotation_deg: {yaw: " + num(r.yaw, 4) + ", pitch: " + num(r.pitch, 4) + ", roll: " + num(r.roll, 4) +
         "}";
    std::string comment;
    if (f.ins_sigma_deg) {
      const auto& g = *f.ins_sigma_deg;
      comment = "1-sigma " + num(g[0], 4) + ", " + num(g[1], 4) + ", " + num(g[2], 4) + " degree";
    }
    if (!f.ins_comment.empty()) comment += (comment.empty() ? "" : "; ") + f.ins_comment;
    if (!comment.empty()) s += "   # " + comment;
    s += "\n";
  }
  return s;
}

bool load_rig_fragment(const std::string& path, RigFragment& out, std::string& error) {
  out = {};
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = "cannot read " + path;
    return false;
  }
  constexpr size_t kMaxBytes = 64 * 1024;  // a rig of 16 units is about 3 kB
  std::string text(kMaxBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<size_t>(in.gcount()));
  if (text.size() > kMaxBytes) {
    error = path + ": larger than 64 kB; expected a rig fragment (lidar.units, ins.rotation_deg)";
    return false;
  }
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    error = path + ":" + std::to_string(e.mark.line + 1) + ": not YAML (" + e.msg + ")";
    return false;
  }
  auto fail = [&](const std::string& what) {
    error = path + ": " + what;
    return false;
  };
  std::string e;
  if (!root.IsMap()) return fail("expected a map with lidar.units and/or ins.rotation_deg");
  if (!only_keys(root, "(top)", {"lidar", "ins"}, e)) return fail(e);
  if (const YAML::Node lidar = root["lidar"]) {
    if (!only_keys(lidar, "lidar", {"units"}, e)) return fail(e);
    const YAML::Node units = lidar["units"];
    if (!units || !units.IsSequence()) return fail("lidar.units: expected a list of units");
    constexpr size_t kMaxUnits = 8;  // as the configuration's lidar.units
    if (units.size() > kMaxUnits)
      return fail("lidar.units: " + std::to_string(units.size()) + " units, expected at most 8");
    for (size_t i = 0; i < units.size(); ++i) {
      const std::string p = "lidar.units[" + std::to_string(i) + "]";
      const YAML::Node u = units[i];
      if (!only_keys(u, p, {"name", "position_m", "rotation_deg"}, e)) return fail(e);
      RigFragment::Unit unit;
      if (!u["name"] || !u["name"].IsScalar() || u["name"].Scalar().empty())
        return fail(p + ".name: expected the unit's name");
      unit.name = u["name"].Scalar();
      const YAML::Node pos = u["position_m"];
      if (!pos || !pos.IsSequence() || pos.size() != 3) return fail(p + ".position_m: expected [x, y, z] in metres");
      for (size_t k = 0; k < 3; ++k)
        if (!read_number(pos[k], p + ".position_m[" + std::to_string(k) + "]", unit.extrinsics.position_m[k], e))
          return fail(e);
      if (!read_rotation(u["rotation_deg"], p + ".rotation_deg", unit.extrinsics.rotation_deg, e)) return fail(e);
      out.units.push_back(unit);
    }
  }
  if (const YAML::Node ins = root["ins"]) {
    if (!only_keys(ins, "ins", {"rotation_deg"}, e)) return fail(e);
    RotationDeg r;
    if (!read_rotation(ins["rotation_deg"], "ins.rotation_deg", r, e)) return fail(e);
    out.ins_rotation_deg = r;
  }
  return true;
}

bool apply_rig_fragment(const RigFragment& f, Config& config, std::string& error) {
  for (const auto& u : f.units) {
    bool found = false;
    for (auto& c : config.lidar.units)
      if (c.name == u.name) {
        c.extrinsics = u.extrinsics;
        found = true;
      }
    if (!found) {
      error = "the fragment's unit '" + u.name + "' is not in the configuration's lidar.units";
      return false;
    }
  }
  if (f.ins_rotation_deg) config.ins.extrinsics.rotation_deg = *f.ins_rotation_deg;
  return true;
}

}  // namespace rhpos::config
