// rhpos inspect: per-unit packets, revolutions and points of a run; rings and points on the target.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tools/rhpos/command.hpp"
#include "tools/simulator/inspect.hpp"

namespace {

using namespace rhpos;

int run(const std::vector<std::string>& argv) {
  using tool::kExitOk, tool::kExitUsage, tool::kExitUserError;
  const auto args = tool::Args::parse(argv);
  if (!args.error.empty()) {
    std::fprintf(stderr, "rhpos inspect: %s\n", args.error.c_str());
    return kExitUsage;
  }
  const auto unknown = args.unknown({"plot", "png", "csv", "tolerance"});
  if (!unknown.empty()) {
    std::fprintf(stderr, "rhpos inspect: unknown option --%s\n", unknown.front().c_str());
    return kExitUsage;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rhpos inspect: expected one RUN_DIR\n");
    return kExitUsage;
  }
  const std::string dir = args.positional[0];
  double tolerance_m = 0.06;
  if (args.has("tolerance")) {
    try {
      tolerance_m = std::stod(args.get("tolerance"));
    } catch (...) {
      tolerance_m = -1;
    }
    if (!(tolerance_m > 0 && tolerance_m < 1)) {
      std::fprintf(stderr, "rhpos inspect: --tolerance: found '%s', expected metres in (0, 1)\n",
                   args.get("tolerance").c_str());
      return kExitUserError;
    }
  }
  sim::InspectResult result;
  std::string error;
  if (!sim::inspect_run(dir, result, error, tolerance_m)) {
    std::fprintf(stderr, "rhpos inspect: %s\n", error.c_str());
    return kExitUserError;
  }
  std::fputs(sim::format_inspect_table(result).c_str(), stdout);
  if (args.has("csv")) {
    std::ofstream out(args.get("csv"));
    out << sim::format_inspect_csv(result);
    if (!out) {
      std::fprintf(stderr, "rhpos inspect: cannot write %s\n", args.get("csv").c_str());
      return kExitUserError;
    }
  }
  if (result.has_truth) {
    // --png is the older name of --plot, kept for scripts that use it.
    const std::string plot_file =
        args.get("plot", args.get("png", (std::filesystem::path(dir) / "inspect.png").string()));
    if (!sim::write_inspect_plot(result, plot_file, error)) {
      std::fprintf(stderr, "rhpos inspect: %s\n", error.c_str());
      return kExitUserError;
    }
    std::printf("plot: %s\n", plot_file.c_str());
  }
  return kExitOk;
}

rhpos::tool::Registration reg({"inspect", "inspect RUN_DIR [--plot FILE] [--csv FILE] [--tolerance M]",
                               "per unit packets, revolutions, points; rings and points on the target against "
                               "distance (table and plot)\n"
                               "\n"
                               "  --plot FILE   the plot (default RUN_DIR/inspect.png); PNG or SVG by the name's\n"
                               "                extension, .png or .svg (--png FILE: the same, older name)",
                               &run});

}  // namespace
