// rhpos decode: decodes any LiDAR capture (pcap) for a check on site, per point CSV and a JSON summary.

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "drivers/lidar/capture_decode.hpp"
#include "tools/rhpos/command.hpp"

namespace {

using namespace rhpos;

bool parse_number(const std::string& text, double lo, double hi, double& out) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || errno != 0 || !(v >= lo && v <= hi)) return false;
  out = v;
  return true;
}

int run(const std::vector<std::string>& argv) {
  const auto args = tool::Args::parse(argv);
  if (!args.error.empty()) {
    std::fprintf(stderr, "rhpos decode: %s\n", args.error.c_str());
    return tool::kExitUsage;
  }
  const auto unknown = args.unknown({"profile", "port", "csv", "json", "cut-angle", "return-mode", "config"});
  if (!unknown.empty()) {
    std::fprintf(stderr, "rhpos decode: unknown option --%s\n", unknown.front().c_str());
    return tool::kExitUsage;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rhpos decode: expected one capture file (PCAP), got %zu arguments\n",
                 args.positional.size());
    return tool::kExitUsage;
  }
  lidar::CaptureDecodeOptions options;
  const std::string profile = args.get("profile", "gu16");
  if (!lidar::parse_profile_name(profile.c_str(), options.profile)) {
    std::fprintf(stderr, "rhpos decode: --profile '%s' unknown, expected gu16 or vlp16\n", profile.c_str());
    return tool::kExitUserError;
  }
  if (args.has("port")) {
    double port = 0;
    if (!parse_number(args.get("port"), 1, 65535, port) || port != static_cast<int>(port)) {
      std::fprintf(stderr, "rhpos decode: --port '%s' is not a UDP port, expected an integer 1-65535\n",
                   args.get("port").c_str());
      return tool::kExitUserError;
    }
    options.ports.push_back(static_cast<int>(port));
  }
  if (args.has("cut-angle") && !parse_number(args.get("cut-angle"), 0, 360, options.cut_angle_deg)) {
    std::fprintf(stderr, "rhpos decode: --cut-angle '%s' invalid, expected degrees 0-360\n",
                 args.get("cut-angle").c_str());
    return tool::kExitUserError;
  }
  if (args.has("return-mode")) {
    const std::string m = args.get("return-mode");
    if (m == "strongest") options.return_mode = config::ReturnMode::kStrongest;
    else if (m == "last") options.return_mode = config::ReturnMode::kLast;
    else if (m == "dual") options.return_mode = config::ReturnMode::kDual;
    else {
      std::fprintf(stderr, "rhpos decode: --return-mode '%s' unknown, expected strongest, last or dual\n", m.c_str());
      return tool::kExitUserError;
    }
  }
  config::Config loaded;
  if (args.has("config")) {
    const auto r = config::load_config_file(args.get("config"));
    if (!r.ok()) {
      std::fprintf(stderr, "%s", config::format_errors(r.errors, args.get("config")).c_str());
      return tool::kExitUserError;
    }
    loaded = r.config;
    if (args.has("port")) {  // keep only the unit of that port
      std::vector<config::LidarUnit> keep;
      for (const auto& u : loaded.lidar.units)
        if (u.port == options.ports.front()) keep.push_back(u);
      if (keep.empty()) {
        std::fprintf(stderr, "rhpos decode: no unit of %s listens on port %d\n", args.get("config").c_str(),
                     options.ports.front());
        return tool::kExitUserError;
      }
      loaded.lidar.units = keep;
    }
    options.lidar = &loaded.lidar;
  }

  std::FILE* csv = nullptr;
  if (args.has("csv")) {
    csv = std::fopen(args.get("csv").c_str(), "w");
    if (!csv) {
      std::fprintf(stderr, "rhpos decode: cannot create %s: %s\n", args.get("csv").c_str(), std::strerror(errno));
      return tool::kExitUserError;
    }
  }
  const auto result = lidar::decode_capture(args.positional[0], options, csv);
  if (csv && std::fclose(csv) != 0) {
    std::fprintf(stderr, "rhpos decode: writing %s failed: %s\n", args.get("csv").c_str(), std::strerror(errno));
    return tool::kExitUserError;
  }
  if (!result.opened) {
    std::fprintf(stderr, "rhpos decode: %s\n", result.error.c_str());
    if (csv) std::remove(args.get("csv").c_str());
    return tool::kExitUserError;
  }
  const std::string json = lidar::capture_summary_json(result);
  if (args.has("json")) {
    std::FILE* f = std::fopen(args.get("json").c_str(), "w");
    if (!f || std::fputs(json.c_str(), f) < 0 || std::fclose(f) != 0) {
      std::fprintf(stderr, "rhpos decode: cannot write %s: %s\n", args.get("json").c_str(), std::strerror(errno));
      return tool::kExitUserError;
    }
  }
  std::fputs(lidar::capture_summary_text(result).c_str(), stdout);
  return tool::kExitOk;
}

tool::Registration reg({"decode",
                        "decode PCAP [--profile gu16|vlp16] [--port N] [--csv FILE] [--json FILE] [--cut-angle DEG] "
                        "[--return-mode strongest|last|dual] [--config FILE]",
                        "decodes a LiDAR capture: points as CSV, counters and profile check as JSON", &run});

}  // namespace
