// rhpos evaluate: a replay against the run's truth — the paper's Table 1 (mean Hausdorff, eq. 30),
// time-aligned ATE, a plot like the paper's Fig. 5, report.md and the JSON of cli.md.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tools/replay/evaluation.hpp"
#if __has_include("tools/evaluate/perception_evaluation.hpp")
#include "tools/evaluate/perception_evaluation.hpp"
#define RHPOS_HAVE_PERCEPTION_EVAL 1
#endif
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
  replay::TrajectoryEvaluation e;
  std::string error;
  if (!replay::evaluate_trajectories(run_dir, replay_dir, e, error)) {
    std::fprintf(stderr, "rhpos evaluate: %s\n", error.c_str());
    return tool::kExitUserError;
  }
  std::string json = "{\n";
  json.append(replay::trajectory_json_members(e));
  std::string report = "# Evaluation of ";
  report.append(replay_dir).append(" against ").append(run_dir).append("\n\n").append(replay::trajectory_report_md(e));
  const std::filesystem::path out(replay_dir);
  const std::string png = (out / "fig5.png").string();
  if (replay::write_fig5_png(e, png, error)) {
    report.append("\n![true path, LiDAR and fused, Y-X and Y-Z views (like the paper's Fig. 5)](fig5.png)\n");
  } else {
    std::fprintf(stderr, "rhpos evaluate: no plot: %s\n", error.c_str());
    error.clear();
  }
#ifdef RHPOS_HAVE_PERCEPTION_EVAL
  // The perception figures of the same run (both modes), next to the trajectory figures.
  evaluate::PerceptionReport perception;
  if (evaluate::evaluate_perception(evaluate::RunFolder{run_dir}, perception, error)) {
    json.append(",\n  ").append(evaluate::perception_json_member(perception));
    report.append("\n").append(evaluate::perception_report_md(perception));
  } else {
    std::fprintf(stderr, "rhpos evaluate: no perception figures: %s\n", error.c_str());
  }
#endif
  json.append("\n}\n");
  {
    std::ofstream md(out / "report.md");
    if (!md) {
      std::fprintf(stderr, "rhpos evaluate: cannot write %s\n", (out / "report.md").c_str());
      return tool::kExitUserError;
    }
    md << report;
  }
  if (args.has("json")) {
    std::ofstream js(args.get("json"));
    if (!js) {
      std::fprintf(stderr, "rhpos evaluate: cannot write the JSON file %s\n", args.get("json").c_str());
      return tool::kExitUserError;
    }
    js << json;
  }
  std::fputs(report.c_str(), stdout);
  return tool::kExitOk;
}

tool::Registration reg({"evaluate", "evaluate RUN_DIR REPLAY_DIR [--json FILE]",
                        "Table 1 (mean Hausdorff), ATE, plot and report.md of a replay against the run's truth", &run});

}  // namespace
