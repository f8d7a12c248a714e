// rhpos replay: a recorded run through the daemon's pipeline (fusion::Localizer), single-threaded
// and deterministic; the files it writes and their columns are tools/replay/replay_files.hpp's table.

#include <cstdio>
#include <string>
#include <vector>

#include "tools/replay/replay.hpp"
#include "tools/replay/replay_files.hpp"
#include "tools/rhpos/command.hpp"

namespace {

using namespace rhpos;

cli::Spec spec() {
  cli::Spec s;
  s.summary = "runs a recorded run through the daemon's pipeline: poses.csv, fixes.csv, frames.csv, ins.csv";
  s.description =
      "Feeds a recorded-run folder (lidar.pcap, ins.log, config.yaml; formats.md) through the same perception and "
      "fusion code rhposd runs, in time order, single-threaded and deterministic: the same run and options give "
      "the same files. A summary of the counters goes to stdout, progress to stderr.";
  s.positionals = {{"RUN_DIR", "the recorded-run folder (rhpos simulate, rhpos record)"}};
  s.options = {{.name = "out", .arg = "DIR", .help = "the folder to write the files into (created when missing)",
                .required = true}};
  for (auto& o : tool::pipeline_mode_options()) s.options.push_back(o);
  s.options.push_back(tool::quiet_option());
  s.examples = {"rhpos replay RUN --out REP", "rhpos replay RUN --mode full --perception refined --out REP"};
  s.details = replay::replay_files_text();
  return s;
}

int run(const cli::Parsed& args) {
  replay::ReplayOptions o;
  o.run_dir = args.positional[0];
  o.out_dir = args.get("out");
  if (!tool::parse_pipeline_modes(args, "replay", o.mode, o.perception)) return tool::kExitUsage;
  cli::Progress progress("replay", 0, "s of the run", args.has("quiet"));
  o.on_progress = [&](double done_s, double total_s) {
    progress.set_total(total_s);
    progress.update(done_s);
  };
  replay::ReplaySummary s;
  std::string error;
  const bool ok = replay::run_replay(o, s, error);
  progress.finish();
  if (!ok) {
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
              static_cast<unsigned long long>(s.perception_counters.frames),
              static_cast<unsigned long long>(s.perception_counters.fixes_found),
              static_cast<unsigned long long>(c.fixes_accepted), static_cast<unsigned long long>(c.fixes_rejected),
              static_cast<unsigned long long>(s.perception_counters.fixes_inconsistent));
  std::printf("  INS lines %llu (used %llu, bad %llu), LiDAR datagrams %llu (bad %llu), handovers %llu, ZUPTs %llu\n",
              static_cast<unsigned long long>(s.ins_lines), static_cast<unsigned long long>(s.ins_used),
              static_cast<unsigned long long>(s.ins_bad), static_cast<unsigned long long>(s.lidar_datagrams),
              static_cast<unsigned long long>(s.lidar_bad_packets), static_cast<unsigned long long>(c.handovers),
              static_cast<unsigned long long>(c.zero_velocity_updates));
  uint64_t refused = 0;
  for (const uint64_t n : c.ins_refused) refused += n;
  std::printf("  INS samples refused as implausible %llu, persistent INS steps taken up %llu\n",
              static_cast<unsigned long long>(refused), static_cast<unsigned long long>(c.ins_steps_accepted));
  for (const auto& f : s.files) cli::print_wrote(f);
  return tool::kExitOk;
}

const tool::Registration reg("replay", spec(), &run);

}  // namespace
