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

cli::Spec spec() {
  cli::Spec s;
  s.summary = "scores a replay against the run's truth: Table 1, ATE, fixes, honesty; report.md, fig5.png, fig5.svg";
  s.description =
      "Reads what rhpos replay wrote (poses.csv, fixes.csv, frames.csv, ins.csv, summary.json) and the run's "
      "truth.csv (simulated runs only) and scores them: the paper's Table 1 (mean Hausdorff distance, eq. 30), "
      "time-aligned error, each fix against the truth and the Cramer-Rao bound, and whether the stated standard "
      "deviations are honest. Writes report.md, fig5.png and fig5.svg into REPLAY_DIR and prints the report on "
      "stdout. The plot: true path, LiDAR fixes and fused output in the Y-X and Y-Z views, then the fused error "
      "in X, Y and Z (cm) against time inside the band of +-3 stated std (poses.csv std_*) around zero.";
  s.positionals = {{"RUN_DIR", "the recorded-run folder, with truth.csv"},
                   {"REPLAY_DIR", "what rhpos replay wrote for it"}};
  s.options = {{.name = "json", .arg = "FILE", .help = "also write the figures as JSON (members below)"},
               tool::quiet_option()};
  s.examples = {"rhpos evaluate RUN REP --json REP/figures.json"};
  s.details =
      "JSON members:\n"
      "  mean_hausdorff_cm.{lidar,ins,fused}.{yx,yz,xyz}, ate_rmse_cm.*, max_error_cm.*, output_rate_hz,\n"
      "  fixes_rejected, fused_over_lidar_xyz: the trajectories (eq. 30 and time-aligned error), cm and Hz;\n"
      "  perception.<mode>.{fix_error_cm{median,p95,by_distance[],by_rings[]}, crlb_ratio_median,\n"
      "    detection_rate, false_fixes, fixes_off_target, fixes_while_hidden, frames, eligible_frames}:\n"
      "    each fix of fixes.csv against the truth at its time; bins of 2 m of horizontal distance\n"
      "    reference point to target, ring classes 1-2, 3-4, 5+; bound = known-radius Cramer-Rao bound\n"
      "    of the fix's points (method.md); detection among frames with >= 2 true rings on the target;\n"
      "    false = > 10 cm off the true target, or while the target is hidden;\n"
      "  fix_error_over_std_rms.{x,y,z,by_distance[],by_rings[]}: RMS per T axis of the fix's reference\n"
      "    point error / the std fusion used (1 honest, > 1 overconfident);\n"
      "  good_fixes_refused: of the fixes within 3 cm and 3 std of the truth, the fraction the gate refused;\n"
      "  valid_pose.{scored_on,poses,max_error_cm,over_3sigma_fraction,error_over_std_rms{x,y,z}}: what\n"
      "    the outputs carried (outputs.csv) flagged fused valid (status bit 0), each against the truth when\n"
      "    it went out: largest 3-D error, fraction with |error| > 3 std on any axis, RMS of error / std\n"
      "    per axis (a replay without outputs.csv: poses.csv at the poses' own times);\n"
      "  availability: of the poses with a fix found within 0.3 s before them, the fraction flagged valid;\n"
      "  guidance (a run with guidance-truth.csv: a curved roadway): rows, valid_rows, head_valid_rows,\n"
      "    head_position_rms_cm, figures.<column>.{unit,samples,rms,max_abs,error_over_std_rms,\n"
      "    over_3sigma_fraction}: guidance.csv against the truth at the pose's time, the point's figures on\n"
      "    rows flagged valid (status bit 0), the head's on rows with the head valid (bit 2).\n";
  return s;
}

int run(const cli::Parsed& args) {
  const std::string run_dir = args.positional[0], replay_dir = args.positional[1];
  // The scoring's longest step, labelling the run's revolutions with the truth, reports its progress.
  cli::Progress progress("evaluate", 0, "s of the run scored", args.has("quiet"));
  replay::EvaluationOptions options;
  options.on_progress = [&](double done_s, double total_s) {
    progress.set_total(total_s);
    progress.update(done_s);
  };
  replay::Evaluation e;
  std::string error;
  if (!replay::evaluate_replay(run_dir, replay_dir, options, e, error)) {
    progress.finish();
    std::fprintf(stderr, "rhpos evaluate: %s\n", error.c_str());
    return tool::kExitUserError;
  }
  std::string report = "# Evaluation of ";
  report.append(replay_dir).append(" against ").append(run_dir).append("\n\n");
  report.append(replay::trajectory_report_md(e.trajectory)).append("\n").append(replay::fix_report_md(e));
  if (e.guidance.present) report.append("\n").append(replay::guidance_report_md(e.guidance));
  const std::filesystem::path out(replay_dir);
  // The PNG for report.md, the SVG beside it for print and editing (text stays text).
  std::vector<std::string> written;
  bool png_written = false;
  for (const std::string name : {"fig5.png", "fig5.svg"}) {
    const std::string path = (out / name).string();
    if (replay::write_fig5_plot(e.trajectory, path, error)) {
      png_written = png_written || name == "fig5.png";
      written.push_back(path);
    } else {
      std::fprintf(stderr, "rhpos evaluate: no plot: %s\n", error.c_str());
      error.clear();
    }
  }
  if (png_written)
    report.append(
        "\n![true path, LiDAR and fused, Y-X and Y-Z views (like the paper's Fig. 5); fused error against time "
        "inside its stated ±3σ](fig5.png)\n");
  const std::string md = (out / "report.md").string();
  {
    std::ofstream f(md);
    f << report;
    f.close();
    if (!f) {
      progress.finish();
      std::fprintf(stderr, "rhpos evaluate: cannot write %s\n", md.c_str());
      return tool::kExitUserError;
    }
  }
  written.push_back(md);
  if (args.has("json")) {
    std::ofstream js(args.get("json"));
    js << replay::evaluation_json(e);
    js.close();
    if (!js) {
      progress.finish();
      std::fprintf(stderr, "rhpos evaluate: cannot write the JSON file %s\n", args.get("json").c_str());
      return tool::kExitUserError;
    }
    written.push_back(args.get("json"));
  }
  progress.finish();
  std::fputs(report.c_str(), stdout);
  for (const auto& f : written) cli::print_wrote(f);
  return tool::kExitOk;
}

const tool::Registration reg("evaluate", spec(), &run);

}  // namespace
