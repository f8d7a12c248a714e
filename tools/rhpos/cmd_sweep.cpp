// rhpos sweep: N simulated worlds through simulate -> replay -> evaluate, in-process; each headline
// figure's median, 90th percentile and worst over the worlds, with the worst world's seed.

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "tools/replay/sweep.hpp"
#include "tools/rhpos/command.hpp"

namespace {

using namespace rhpos;

bool parse_count(const std::string& s, uint64_t& out) {
  char* end = nullptr;
  out = std::strtoull(s.c_str(), &end, 10);
  return !s.empty() && s[0] != '-' && end == s.c_str() + s.size();
}

int run(const std::vector<std::string>& argv) {
  const auto args = tool::Args::parse(argv, {"keep"});
  if (!args.error.empty()) {
    std::fprintf(stderr, "rhpos sweep: %s\n", args.error.c_str());
    return tool::kExitUsage;
  }
  const auto unknown =
      args.unknown({"seconds", "out", "first-seed", "scenario", "mode", "perception", "json", "keep", "config"});
  if (!unknown.empty()) {
    std::fprintf(stderr, "rhpos sweep: unknown option --%s\n", unknown.front().c_str());
    return tool::kExitUsage;
  }
  uint64_t n = 0;
  if (args.positional.size() != 1 || !parse_count(args.positional[0], n) || n < 1 || n > 100000) {
    std::fprintf(stderr, "rhpos sweep: expected N, the number of worlds (a positive integer)\n");
    return tool::kExitUsage;
  }
  replay::SweepOptions o;
  o.worlds = static_cast<int>(n);
  o.out_dir = args.get("out", "sweep");
  o.scenario = args.get("scenario", "random");
  o.rig_path = args.get("config");
  o.keep = args.has("keep");
  if (args.has("seconds")) {
    const std::string s = args.get("seconds");
    char* end = nullptr;
    o.seconds = std::strtod(s.c_str(), &end);
    if (s.empty() || end != s.c_str() + s.size() || !(o.seconds > 0)) {
      std::fprintf(stderr, "rhpos sweep: --seconds: found '%s', expected a positive number of seconds\n", s.c_str());
      return tool::kExitUserError;
    }
  }
  if (args.has("first-seed") && !parse_count(args.get("first-seed"), o.first_seed)) {
    std::fprintf(stderr, "rhpos sweep: --first-seed: found '%s', expected a non-negative integer\n",
                 args.get("first-seed").c_str());
    return tool::kExitUserError;
  }
  if (!tool::parse_pipeline_modes(args, "sweep", o.mode, o.perception)) return tool::kExitUsage;
  o.progress = [](const std::string& line) {
    std::fprintf(stderr, "rhpos sweep: %s\n", line.c_str());
    std::fflush(stderr);
  };
  replay::SweepResult r;
  std::string error;
  if (!replay::run_sweep(o, r, error)) {
    std::fprintf(stderr, "rhpos sweep: %s\n", error.c_str());
    if (o.scenario == "random") std::fprintf(stderr, "rhpos sweep: (--scenario NAME picks another scenario)\n");
    return tool::kExitUserError;
  }
  std::fputs(replay::sweep_text(r).c_str(), stdout);
  std::printf("wrote %s/worlds.csv\n", o.out_dir.c_str());
  if (args.has("json")) {
    std::ofstream js(args.get("json"));
    if (!js) {
      std::fprintf(stderr, "rhpos sweep: cannot write the JSON file %s\n", args.get("json").c_str());
      return tool::kExitUserError;
    }
    js << replay::sweep_json(r);
    std::printf("wrote %s\n", args.get("json").c_str());
  }
  return r.failed == static_cast<int>(r.worlds.size()) ? tool::kExitUserError : tool::kExitOk;
}

tool::Registration reg(
    {"sweep",
     "sweep N [--seconds S] [--out DIR] [--first-seed K] [--scenario NAME] [--mode M] [--perception P] [--json F] "
     "[--keep]",
     "N simulated worlds through simulate, replay and evaluate: each figure's median, p90 and worst with its seed\n"
     "\n"
     "  N                  number of worlds, seeds K .. K+N-1\n"
     "  --seconds S        simulated seconds per world (default: the scenario's duration)\n"
     "  --out DIR          worlds.csv (one row per world) and, with --keep, world-<seed>/{run,replay} (default: sweep)\n"
     "  --first-seed K     first seed (default: 1)\n"
     "  --scenario NAME    simulator scenario (default: random; s-curve, static-grid, ... as rhpos simulate)\n"
     "  --config FILE      rig configuration (default: the simulator's default rig)\n"
     "  --mode M           fusion mode for the replay: paper, full, strapdown (default: the run's configuration)\n"
     "  --perception P     perception mode for the replay: paper, refined (default: the run's configuration)\n"
     "  --json F           write {scenario, seconds, worlds, failed, seeds, figures.<name>.{median, p90, worst,\n"
     "                     worst_seed, worst_is, worlds}} (default: none)\n"
     "  --keep             keep every world's folders (default: each is deleted once scored)\n"
     "\n"
     "  Figures are the evaluation's (rhpos evaluate --help). worst is the largest value for error-like figures\n"
     "  and the smallest for rates (detection_rate, availability, output_rate_hz), as worst_is says; p90 is the\n"
     "  value 90 % of the worlds are at least as good as. Progress goes to stderr.",
     &run});

}  // namespace
