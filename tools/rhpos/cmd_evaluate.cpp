// rhpos evaluate: what a replay produced, against the run's truth — the paper's Table 1 (mean
// Hausdorff, eq. 30), time-aligned ATE, the fixes against the truth and the Cramer-Rao bound, the
// honesty of the stated uncertainties, a plot like the paper's Fig. 5, report.md and the JSON of cli.md.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tools/replay/evaluation.hpp"
#include "tools/rhpos/command.hpp"

namespace {

using namespace rhpos;

int run(const std::vector<std::string>& argv) {
  const auto args = tool::Args::parse(argv);
  if (!args.error.empty()) {
    std::fprintf(stderr, "rhpos evaluate: %s\n", args.error.c_str());
    return tool::kExitUsage;
  }
  const auto unknown = args.unknown({"json"});
  if (!unknown.empty()) {
    std::fprintf(stderr, "rhpos evaluate: unknown option --%s\n", unknown.front().c_str());
    return tool::kExitUsage;
  }
  if (args.positional.size() != 2) {
    std::fprintf(stderr, "rhpos evaluate: expected RUN_DIR REPLAY_DIR, got %zu arguments\n", args.positional.size());
    return tool::kExitUsage;
  }
  const std::string run_dir = args.positional[0], replay_dir = args.positional[1];
  replay::Evaluation e;
  std::string error;
  if (!replay::evaluate_replay(run_dir, replay_dir, replay::EvaluationOptions{}, e, error)) {
    std::fprintf(stderr, "rhpos evaluate: %s\n", error.c_str());
    return tool::kExitUserError;
  }
  std::string report = "# Evaluation of ";
  report.append(replay_dir).append(" against ").append(run_dir).append("\n\n");
  report.append(replay::trajectory_report_md(e.trajectory)).append("\n").append(replay::fix_report_md(e));
  const std::filesystem::path out(replay_dir);
  // The PNG for report.md, the SVG beside it for print and editing (text stays text).
  bool png_written = false;
  for (const std::string name : {"fig5.png", "fig5.svg"}) {
    if (replay::write_fig5_plot(e.trajectory, (out / name).string(), error)) {
      png_written = png_written || name == "fig5.png";
    } else {
      std::fprintf(stderr, "rhpos evaluate: no plot: %s\n", error.c_str());
      error.clear();
    }
  }
  if (png_written)
    report.append(
        "\n![true path, LiDAR and fused, Y-X and Y-Z views (like the paper's Fig. 5); fused error against time "
        "inside its stated ±3σ](fig5.png)\n");
  {
    std::ofstream md(out / "report.md");
    if (!md) {
      std::fprintf(stderr, "rhpos evaluate: cannot write %s\n", (out / "report.md").c_str());
      return tool::kExitUserError;
    }
    md << report;
  }
  std::fputs(report.c_str(), stdout);
  std::printf("wrote %s\n", (out / "report.md").c_str());
  if (args.has("json")) {
    std::ofstream js(args.get("json"));
    if (!js) {
      std::fprintf(stderr, "rhpos evaluate: cannot write the JSON file %s\n", args.get("json").c_str());
      return tool::kExitUserError;
    }
    js << replay::evaluation_json(e);
    std::printf("wrote %s\n", args.get("json").c_str());
  }
  return tool::kExitOk;
}

tool::Registration reg(
    {"evaluate", "evaluate RUN_DIR REPLAY_DIR [--json FILE]",
     "scores a replay (poses.csv, fixes.csv, frames.csv, ins.csv) against the run's truth: Table 1, ATE, fixes, "
     "honesty; report.md, fig5.png and fig5.svg in REPLAY_DIR\n"
     "\n"
     "  The plot fig5.png (and the same as fig5.svg, text kept as text): true path, LiDAR fixes and fused\n"
     "  output in the Y-X and Y-Z views, then the fused error in X, Y and Z (cm) against time inside the\n"
     "  band of +-3 stated std (poses.csv std_*) around zero.\n"
     "\n"
     "  --json FILE   also write the figures as JSON (default: none). Members:\n"
     "    mean_hausdorff_cm.{lidar,ins,fused}.{yx,yz,xyz}, ate_rmse_cm.*, max_error_cm.*, output_rate_hz,\n"
     "    fixes_rejected, fused_over_lidar_xyz: the trajectories (eq. 30 and time-aligned error);\n"
     "    perception.<mode>.{fix_error_cm{median,p95,by_distance[],by_rings[]}, crlb_ratio_median,\n"
     "      detection_rate, false_fixes, fixes_off_target, fixes_while_hidden, frames, eligible_frames}:\n"
     "      each fix of fixes.csv against the truth at its time; bins of 2 m of horizontal distance\n"
     "      reference point to target, ring classes 1-2, 3-4, 5+; bound = known-radius Cramer-Rao bound\n"
     "      of the fix's points (method.md); detection among frames with >= 2 true rings on the target;\n"
     "      false = > 10 cm off the true target, or while the target is hidden;\n"
     "    fix_error_over_std_rms.{x,y,z,by_distance[],by_rings[]}: RMS per T axis of the fix's reference\n"
     "      point error / the std fusion used (1 honest, > 1 overconfident);\n"
     "    good_fixes_refused: of the fixes within 3 cm and 3 std of the truth, the fraction the gate refused;\n"
     "    valid_pose.{poses,max_error_cm,over_3sigma_fraction,error_over_std_rms{x,y,z}}: poses flagged\n"
     "      fused valid (status bit 0): largest 3-D error, fraction with |error| > 3 std on any axis,\n"
     "      RMS of error / std per axis;\n"
     "    availability: of the poses with a fix found within 0.3 s before them, the fraction flagged valid.",
     &run});

}  // namespace
