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

cli::Spec spec() {
  cli::Spec s;
  s.summary = "per unit packets, revolutions, points; rings and points on the target against distance";
  s.description =
      "Reads a recorded-run folder and prints, per LiDAR unit, the packets, revolutions and points; with the "
      "run's truth (simulated runs) also the rings and points on the target against distance, as a table and a "
      "plot.";
  s.positionals = {{"RUN_DIR", "the recorded-run folder"}};
  s.options = {
      {.name = "plot", .arg = "FILE",
       .help = "the plot (runs with truth.csv only): PNG or SVG by the name's extension, .png or .svg",
       .default_text = "RUN_DIR/inspect.png"},
      {.name = "png", .arg = "FILE", .help = "the same as --plot (the older name)"},
      {.name = "csv", .arg = "FILE", .help = "also write the table as CSV"},
      {.name = "tolerance", .arg = "M", .help = "a point this close to the true sphere is on the target, m (0-1)",
       .default_value = "0.06"},
      tool::quiet_option()};
  s.examples = {"rhpos inspect RUN --csv RUN/inspect.csv"};
  return s;
}

int run(const rhpos::cli::Parsed& args) {
  using tool::kExitOk, tool::kExitUserError;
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
  cli::Progress progress("inspect", 0, "s of the capture read", args.has("quiet"));
  const bool ok = sim::inspect_run(dir, result, error, tolerance_m, [&](double done_s) { progress.update(done_s); });
  progress.finish();
  if (!ok) {
    std::fprintf(stderr, "rhpos inspect: %s\n", error.c_str());
    return kExitUserError;
  }
  std::fputs(sim::format_inspect_table(result).c_str(), stdout);
  std::vector<std::string> written;
  if (args.has("csv")) {
    std::ofstream out(args.get("csv"));
    out << sim::format_inspect_csv(result);
    out.close();
    written.push_back(args.get("csv"));
    if (!out) {
      std::fprintf(stderr, "rhpos inspect: cannot write %s\n", args.get("csv").c_str());
      return kExitUserError;
    }
  }
  if (result.has_truth) {
    // --png is the older name of --plot, kept for scripts that use it.
    const std::string plot_file = args.has("plot")  ? args.get("plot")
                                  : args.has("png") ? args.get("png")
                                                    : (std::filesystem::path(dir) / "inspect.png").string();
    if (!sim::write_inspect_plot(result, plot_file, error)) {
      std::fprintf(stderr, "rhpos inspect: %s\n", error.c_str());
      return kExitUserError;
    }
    written.push_back(plot_file);
  }
  for (const auto& f : written) cli::print_wrote(f);
  return kExitOk;
}

const rhpos::tool::Registration reg("inspect", spec(), &run);

}  // namespace
