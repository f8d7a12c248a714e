// rhpos replay: a recorded run through the daemon's pipeline (fusion::Localizer), single-threaded
// and deterministic; writes poses.csv (INS rate), fixes.csv (LiDAR-only), frames.csv (what perception
// made of each frame), ins.csv (INS-only); columns in tools/replay/replay.hpp and --help.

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
  if (!tool::parse_pipeline_modes(args, "replay", o.mode, o.perception)) return tool::kExitUsage;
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
  uint64_t refused = 0;
  for (const uint64_t n : c.ins_refused) refused += n;
  std::printf("  INS samples refused as implausible %llu, persistent INS steps taken up %llu\n",
              static_cast<unsigned long long>(refused), static_cast<unsigned long long>(c.ins_steps_accepted));
  return tool::kExitOk;
}

tool::Registration reg({"replay", "replay RUN_DIR [--mode paper|full|strapdown] [--perception paper|refined] --out DIR",
                        "runs a recorded run through the daemon's pipeline: poses.csv, fixes.csv, frames.csv, ins.csv\n"
                        "\n"
                        "  --mode M          fusion mode (default: the run's config.yaml)\n"
                        "  --perception P    perception mode (default: the run's config.yaml)\n"
                        "  --out DIR         output folder (required)\n"
                        "\n"
                        "  poses.csv  t,x,y,z,yaw,pitch,roll,std_x,std_y,std_z,status (status bits: 0 fused valid,\n"
                        "             1 fix fresh, 2 INS ok, 3 degraded, 4 dead reckoning, 5 LiDAR only, 6 initialising)\n"
                        "  fixes.csv  t,x,y,z,yaw,pitch,roll,std_x,std_y,std_z,status,nis,target_id,range_m,method,rings,\n"
                        "             points,t_applied,c_x,c_y,c_z,fix_std_x,fix_std_y,fix_std_z,crlb_m: each fix fusion\n"
                        "             got; x,y,z the LiDAR-only reference point in T, std_* the std fusion used, status\n"
                        "             the outcome (accepted, rejected_gate, ...), c_* the centre in B, fix_std_* its std\n"
                        "             from perception, crlb_m the known-radius Cramer-Rao bound of its points\n"
                        "  frames.csv t,result: per perception frame, fix, tracker_refused or the no-fix reason\n"
                        "  ins.csv    t,x,y,z,yaw,pitch,roll,mode: the INS alone", &run});

}  // namespace
