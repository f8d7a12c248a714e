// rhpos replay: a recorded run through the daemon's pipeline (fusion::Localizer), single-threaded
// and deterministic; writes poses.csv (INS rate), fixes.csv (LiDAR-only), ins.csv (INS-only).

#include <cstdio>
#include <string>
#include <vector>

#include "tools/replay/replay.hpp"
#include "tools/rhpos/command.hpp"

namespace {

using namespace rhpos;

int run(const std::vector<std::string>& argv) {
  const auto args = tool::Args::parse(argv);
  if (!args.error.empty()) {
    std::fprintf(stderr, "rhpos replay: %s\n", args.error.c_str());
    return tool::kExitUsage;
  }
  const auto unknown = args.unknown({"mode", "perception", "out"});
  if (!unknown.empty()) {
    std::fprintf(stderr, "rhpos replay: unknown option --%s\n", unknown.front().c_str());
    return tool::kExitUsage;
  }
  if (args.positional.size() != 1 || !args.has("out")) {
    std::fprintf(stderr, "rhpos replay: expected RUN_DIR and --out DIR\n");
    return tool::kExitUsage;
  }
  replay::ReplayOptions o;
  o.run_dir = args.positional[0];
  o.out_dir = args.get("out");
  if (args.has("mode")) {
    const std::string m = args.get("mode");
    if (m == "paper") o.mode = fusion::FilterMode::kPaper;
    else if (m == "full") o.mode = fusion::FilterMode::kFull;
    else if (m == "strapdown") o.mode = fusion::FilterMode::kStrapdown;
    else {
      std::fprintf(stderr, "rhpos replay: --mode '%s' unknown, expected paper, full or strapdown\n", m.c_str());
      return tool::kExitUsage;
    }
  }
  if (args.has("perception")) {
    const std::string m = args.get("perception");
    if (m == "paper") o.perception = perception::PerceptionMode::kPaper;
    else if (m == "refined") o.perception = perception::PerceptionMode::kRefined;
    else {
      std::fprintf(stderr, "rhpos replay: --perception '%s' unknown, expected paper or refined\n", m.c_str());
      return tool::kExitUsage;
    }
  }
  replay::ReplaySummary s;
  std::string error;
  if (!replay::run_replay(o, s, error)) {
    std::fprintf(stderr, "rhpos replay: %s\n", error.c_str());
    return tool::kExitUserError;
  }
  const auto& c = s.counters;
  std::printf("replay %s (mode %s, perception %s) -> %s\n", o.run_dir.c_str(), s.mode.c_str(), s.perception.c_str(),
              o.out_dir.c_str());
  std::printf("  poses %llu over %.2f s (%.1f Hz), max interval %.4f s, max age at publication %.4f s\n",
              static_cast<unsigned long long>(s.poses), s.last_t_s - s.first_t_s,
              s.last_t_s > s.first_t_s ? (s.poses - 1) / (s.last_t_s - s.first_t_s) : 0.0, s.max_pose_interval_s,
              s.max_pose_age_s);
  std::printf("  frames %llu, fixes found %llu, accepted %llu, rejected by the gate %llu, refused by the tracker %llu\n",
              static_cast<unsigned long long>(c.frames), static_cast<unsigned long long>(c.fixes_found),
              static_cast<unsigned long long>(c.fixes_accepted), static_cast<unsigned long long>(c.fixes_rejected),
              static_cast<unsigned long long>(c.fixes_inconsistent));
  std::printf("  INS lines %llu (used %llu, bad %llu), LiDAR datagrams %llu (bad %llu), handovers %llu, ZUPTs %llu\n",
              static_cast<unsigned long long>(s.ins_lines), static_cast<unsigned long long>(s.ins_used),
              static_cast<unsigned long long>(s.ins_bad), static_cast<unsigned long long>(s.lidar_datagrams),
              static_cast<unsigned long long>(s.lidar_bad_packets), static_cast<unsigned long long>(c.handovers),
              static_cast<unsigned long long>(c.zero_velocity_updates));
  return tool::kExitOk;
}

tool::Registration reg({"replay", "replay RUN_DIR [--mode paper|full|strapdown] [--perception paper|refined] --out DIR",
                        "runs a recorded run through the daemon's pipeline: poses.csv, fixes.csv, ins.csv", &run});

}  // namespace
