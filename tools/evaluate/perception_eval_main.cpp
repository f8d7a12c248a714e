// rhpos-perception-eval RUN_DIR [--json FILE] [--frames CSV] [--mode paper|refined|both]
// Runs the perception evaluation of a recorded run and prints its Markdown table.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "tools/evaluate/perception_evaluation.hpp"

int main(int argc, char** argv) {
  using namespace rhpos;
  std::string run_dir, json_path, frames_path, mode = "both";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--json" || a == "--mode" || a == "--frames") && i + 1 < argc) {
      (a == "--json" ? json_path : a == "--mode" ? mode : frames_path) = argv[++i];
    } else if (a.rfind("--", 0) == 0 || !run_dir.empty()) {
      std::fprintf(stderr, "usage: rhpos-perception-eval RUN_DIR [--json FILE] [--frames CSV] [--mode paper|refined|both]\n");
      return 2;
    } else {
      run_dir = a;
    }
  }
  std::vector<perception::PerceptionMode> modes;
  if (mode == "paper" || mode == "both") modes.push_back(perception::PerceptionMode::kPaper);
  if (mode == "refined" || mode == "both") modes.push_back(perception::PerceptionMode::kRefined);
  if (run_dir.empty() || modes.empty()) {
    std::fprintf(stderr, "usage: rhpos-perception-eval RUN_DIR [--json FILE] [--frames CSV] [--mode paper|refined|both]\n");
    return 2;
  }
  evaluate::PerceptionReport report;
  std::string error;
  if (!evaluate::evaluate_perception({run_dir}, modes, {}, report, error)) {
    std::fprintf(stderr, "rhpos-perception-eval: %s\n", error.c_str());
    return 1;
  }
  std::fputs(evaluate::perception_report_md(report).c_str(), stdout);
  if (!json_path.empty()) {
    std::ofstream js(json_path);
    if (!js) {
      std::fprintf(stderr, "rhpos-perception-eval: cannot write %s\n", json_path.c_str());
      return 1;
    }
    js << evaluate::to_json(report);
  }
  if (!frames_path.empty()) {
    std::ofstream csv(frames_path);
    if (!csv) {
      std::fprintf(stderr, "rhpos-perception-eval: cannot write %s\n", frames_path.c_str());
      return 1;
    }
    csv << evaluate::perception_frames_csv(report);
  }
  return 0;
}
