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

cli::Spec spec() {
  cli::Spec s;
  s.summary = "decodes a LiDAR capture: points as CSV, counters and profile check as JSON";
  s.description =
      "Decodes a LiDAR capture (pcap of the units' UDP packets) for a check on site: the packets, revolutions and "
      "points, whether the packets match the expected profile, and optionally every point as CSV. The summary "
      "goes to stdout.";
  s.positionals = {{"PCAP", "the LiDAR capture"}};
  s.options = {
      {.name = "profile", .arg = "P", .help = "packet profile: gu16 or vlp16", .default_value = "gu16"},
      {.name = "port", .arg = "N", .help = "only the packets to this UDP port, 1-65535", .default_text = "every port"},
      {.name = "csv", .arg = "FILE", .help = "write every point as CSV"},
      {.name = "json", .arg = "FILE", .help = "write the summary as JSON"},
      {.name = "cut-angle", .arg = "DEG", .help = "azimuth where a revolution ends, 0-360 deg",
       .default_text = "the decoder's"},
      {.name = "return-mode", .arg = "M", .help = "strongest, last or dual", .default_text = "the decoder's"},
      {.name = "config", .arg = "FILE", .help = "take the units (with --port: that unit) from this configuration"}};
  s.examples = {"rhpos decode capture.pcap --profile vlp16 --port 2368 --csv points.csv --json summary.json"};
  return s;
}

int run(const rhpos::cli::Parsed& args) {
  lidar::CaptureDecodeOptions options;
  const std::string profile = args.get("profile");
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
  for (const char* f : {"csv", "json"})
    if (args.has(f)) cli::print_wrote(args.get(f));
  return tool::kExitOk;
}

const rhpos::tool::Registration reg("decode", spec(), &run);

}  // namespace
