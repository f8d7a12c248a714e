// rhpos sweep: N simulated worlds through simulate -> replay -> evaluate, in-process; each headline
// figure's median, 90th percentile and worst over the worlds, with the worst world's seed.

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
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

cli::Spec spec() {
  cli::Spec s;
  s.summary = "N simulated worlds through simulate, replay and evaluate: each figure's median, p90 and worst";
  s.description =
      "Simulates N worlds (seeds K .. K+N-1), replays and evaluates each in-process, and reports every headline "
      "figure's median, 90th percentile and worst over the worlds with the worst world's seed. Figures are the "
      "evaluation's (rhpos evaluate --help). worst is the largest value for error-like figures and the smallest "
      "for rates (detection_rate, availability, output_rate_hz), as worst_is says; p90 is the value 90 % of the "
      "worlds are at least as good as. Each world's failures are reported on stderr; the others are scored.";
  s.positionals = {{"N", "number of worlds, a positive integer"}};
  s.options = {
      {.name = "seconds", .arg = "S", .help = "simulated seconds per world", .default_text = "the scenario's duration"},
      {.name = "out", .arg = "DIR",
       .help = "worlds.csv (one row per world) and, with --keep, world-<seed>/{run,replay}", .default_value = "sweep"},
      {.name = "first-seed", .arg = "K", .help = "first seed", .default_value = "1"},
      {.name = "scenario", .arg = "NAME", .help = "simulator scenario: random, or one of rhpos simulate's",
       .default_value = "random"},
      {.name = "config", .arg = "FILE", .help = "rig configuration", .default_text = "the simulator's default rig"},
      {.name = "set", .arg = "KEY=VALUE",
       .help = "override a parameter of the scenario in every world (rhpos simulate NAME --list shows them; not for "
               "random, which draws its own)",
       .repeatable = true}};
  for (auto& o : tool::pipeline_mode_options()) s.options.push_back(o);
  s.options.push_back({.name = "json", .arg = "F",
                       .help = "write {scenario, seconds, worlds, failed, seeds, figures.<name>.{median, p90, worst, "
                               "worst_seed, worst_is, worlds}}"});
  s.options.push_back({.name = "keep", .help = "keep every world's folders (otherwise each is deleted once scored)"});
  s.options.push_back(tool::quiet_option());
  s.examples = {"rhpos sweep 50 --seconds 30 --out SWEEP --json SWEEP/figures.json",
                "rhpos sweep 20 --scenario curved-roadway --set draw_design=1 --out CURVED"};
  return s;
}

int run(const cli::Parsed& args) {
  uint64_t n = 0;
  if (!parse_count(args.positional[0], n) || n < 1 || n > 100000) {
    std::fprintf(stderr, "rhpos sweep: N: found '%s', expected the number of worlds (an integer 1-100000)\n",
                 args.positional[0].c_str());
    return tool::kExitUsage;
  }
  replay::SweepOptions o;
  o.worlds = static_cast<int>(n);
  o.out_dir = args.get("out");
  o.scenario = args.get("scenario");
  o.rig_path = args.get("config");
  o.keep = args.has("keep");
  o.assignments = args.all("set");
  if (args.has("seconds")) {
    const std::string s = args.get("seconds");
    char* end = nullptr;
    o.seconds = std::strtod(s.c_str(), &end);
    if (s.empty() || end != s.c_str() + s.size() || !(o.seconds > 0)) {
      std::fprintf(stderr, "rhpos sweep: --seconds: found '%s', expected a positive number of seconds\n", s.c_str());
      return tool::kExitUserError;
    }
  }
  if (!parse_count(args.get("first-seed"), o.first_seed)) {
    std::fprintf(stderr, "rhpos sweep: --first-seed: found '%s', expected a non-negative integer\n",
                 args.get("first-seed").c_str());
    return tool::kExitUserError;
  }
  if (!tool::parse_pipeline_modes(args, "sweep", o.mode, o.perception)) return tool::kExitUsage;
  cli::Progress progress("sweep", static_cast<double>(n), "worlds", args.has("quiet"));
  o.progress = [](const std::string& line) {
    // The steps show in the progress line; a failed world is a finding and always reported.
    if (line.find(": failed: ") == std::string::npos) return;
    std::fprintf(stderr, "rhpos sweep: %s\n", line.c_str());
    std::fflush(stderr);
  };
  o.on_progress = [&](double done, int) { progress.update(done); };
  replay::SweepResult r;
  std::string error;
  const bool ok = replay::run_sweep(o, r, error);
  progress.finish();
  if (!ok) {
    std::fprintf(stderr, "rhpos sweep: %s\n", error.c_str());
    if (o.scenario == "random") std::fprintf(stderr, "rhpos sweep: (--scenario NAME picks another scenario)\n");
    return tool::kExitUserError;
  }
  std::fputs(replay::sweep_text(r).c_str(), stdout);
  if (o.keep) {
    // Each kept world's folder is emptied before its world runs: what is in it now, the sweep wrote.
    for (const auto& w : r.worlds) {
      const std::filesystem::path world = std::filesystem::path(o.out_dir) / ("world-" + std::to_string(w.seed));
      std::vector<std::string> files;
      std::error_code ec;
      for (auto it = std::filesystem::recursive_directory_iterator(world, ec);
           !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec))
        if (it->is_regular_file()) files.push_back(it->path().string());
      std::sort(files.begin(), files.end());
      for (const auto& f : files) cli::print_wrote(f);
    }
  }
  cli::print_wrote((std::filesystem::path(o.out_dir) / "worlds.csv").string());
  if (args.has("json")) {
    std::ofstream js(args.get("json"));
    js << replay::sweep_json(r);
    js.close();
    if (!js) {
      std::fprintf(stderr, "rhpos sweep: cannot write the JSON file %s\n", args.get("json").c_str());
      return tool::kExitUserError;
    }
    cli::print_wrote(args.get("json"));
  }
  return r.failed == static_cast<int>(r.worlds.size()) ? tool::kExitUserError : tool::kExitOk;
}

const tool::Registration reg("sweep", spec(), &run);

}  // namespace
