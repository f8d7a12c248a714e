// rhpos simulate: the simulated roadheader, written as a recorded run or played live.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "tools/rhpos/command.hpp"
#include "tools/simulator/run.hpp"
#include "tools/simulator/scenario.hpp"

namespace {

using namespace rhpos;

void print_parameters(const sim::Scenario& sc, uint64_t seed) {
  if (sc.name == "random")
    std::printf("parameters of the random world of seed %llu (drawn; override with --set key=value):\n",
                static_cast<unsigned long long>(seed));
  else
    std::printf("parameters of %s (override with --set key=value or --scenario-file FILE):\n", sc.name.c_str());
  for (const auto& p : sc.params.all()) std::printf("  %-24s %-12.6g %s\n", p.key.c_str(), p.value, p.doc.c_str());
}

int run(const std::vector<std::string>& argv) {
  using tool::kExitOk, tool::kExitUsage, tool::kExitUserError;
  const auto args = tool::Args::parse(argv, {"live", "list"});
  if (!args.error.empty()) {
    std::fprintf(stderr, "rhpos simulate: %s\n", args.error.c_str());
    return kExitUsage;
  }
  const auto unknown =
      args.unknown({"out", "seed", "config", "live", "pty-link", "duration", "set", "scenario-file", "list"});
  if (!unknown.empty()) {
    std::fprintf(stderr, "rhpos simulate: unknown option --%s\n", unknown.front().c_str());
    return kExitUsage;
  }
  if (args.positional.size() != 1) {
    std::fprintf(stderr, "rhpos simulate: expected one SCENARIO, one of:");
    for (const auto& n : sim::scenario_names()) std::fprintf(stderr, " %s", n.c_str());
    std::fprintf(stderr, " random\n");
    return kExitUsage;
  }
  uint64_t seed = 1;
  if (args.has("seed")) {
    const std::string s = args.get("seed");
    char* end = nullptr;
    seed = std::strtoull(s.c_str(), &end, 10);
    if (s.empty() || s[0] == '-' || end != s.c_str() + s.size()) {
      std::fprintf(stderr, "rhpos simulate: --seed: found '%s', expected a non-negative integer\n", s.c_str());
      return kExitUserError;
    }
  }
  const std::string rig_path = args.has("config") ? args.get("config") : sim::default_rig_path();
  const config::LoadResult loaded = config::load_config_file(rig_path);
  if (!loaded.ok()) {
    std::fprintf(stderr, "rhpos simulate: %zu error(s) in %s:\n%s\n", loaded.errors.size(), rig_path.c_str(),
                 config::format_errors(loaded.errors, rig_path).c_str());
    return kExitUserError;
  }
  config::Config rig = loaded.config;
  sim::Scenario scenario;
  std::string error;
  const bool random = args.positional[0] == "random";
  if (random) {
    // The whole world, and the rig's configuration, drawn from the seed for the run's length.
    double duration_s = 60;
    if (args.has("duration")) {
      const std::string d = args.get("duration");
      char* end = nullptr;
      duration_s = std::strtod(d.c_str(), &end);
      if (d.empty() || end != d.c_str() + d.size() || !(duration_s > 0)) {
        std::fprintf(stderr, "rhpos simulate: --duration: found '%s', expected a positive number of seconds\n",
                     d.c_str());
        return kExitUserError;
      }
    }
    const config::Config paper_rig = rig;
    if (!sim::make_random_scenario(seed, duration_s, paper_rig, scenario, rig, error)) {
      std::fprintf(stderr, "rhpos simulate: %s\n", error.c_str());
      return kExitUserError;
    }
  } else if (!sim::make_scenario(args.positional[0], scenario, error)) {
    // The paper's scenarios are listed by the library; `random` is made here from the seed.
    std::fprintf(stderr, "rhpos simulate: %s%s\n", error.c_str(),
                 error.rfind("unknown scenario", 0) == 0 ? " random" : "");
    return kExitUsage;
  }
  if (args.has("scenario-file") && !scenario.params.load_file(args.get("scenario-file"), error)) {
    std::fprintf(stderr, "rhpos simulate: %s\n", error.c_str());
    return kExitUserError;
  }
  for (const auto& [name, value] : args.options) {
    if (name == "set" && !scenario.params.set_assignment(value, error)) {
      std::fprintf(stderr, "rhpos simulate: %s\n", error.c_str());
      return kExitUserError;
    }
  }
  if (!random && args.has("duration") && !scenario.params.set("duration_s", args.get("duration"), error)) {
    std::fprintf(stderr, "rhpos simulate: --duration: %s\n", error.c_str());
    return kExitUserError;
  }
  if (random && (args.has("set") || args.has("scenario-file"))) {
    // Overrides of a drawn world change its configuration too (units kept, radius, INS set-up).
    const config::Config paper_rig = loaded.config;
    if (!sim::random_world_config(scenario.params, paper_rig, rig, error)) {
      std::fprintf(stderr, "rhpos simulate: %s\n", error.c_str());
      return kExitUserError;
    }
  }
  if (args.has("list")) {
    print_parameters(scenario, seed);
    return kExitOk;
  }
  const bool live = args.has("live");
  if (!args.has("out") && !live) {
    std::fprintf(stderr, "rhpos simulate: --out RUN_DIR is required (or --live)\n");
    return kExitUsage;
  }
  sim::SimulationSetup setup;
  if (!sim::build_setup(scenario, rig, seed, setup, error)) {
    std::fprintf(stderr, "rhpos simulate: %s\n", error.c_str());
    return kExitUserError;
  }
  for (const auto& n : setup.notes) std::fprintf(stderr, "rhpos simulate: note: %s\n", n.c_str());

  sim::RunOptions options;
  options.out_dir = args.get("out");
  options.live = live;
  options.pty_link = args.get("pty-link");
  options.seed = seed;
  options.rig_source = random ? rig_path + " (units, survey and machine drawn from for the random world)" : rig_path;
  options.on_pty_ready = [&](const std::string& path) {
    std::printf("INS pseudo-terminal: %s\n", path.c_str());
    if (!options.pty_link.empty()) std::printf("INS pseudo-terminal link: %s\n", options.pty_link.c_str());
    std::printf("LiDAR UDP to 127.0.0.1 ports:");
    for (const auto& u : setup.config.lidar.units) std::printf(" %d", u.port);
    std::printf("\n");
    std::fflush(stdout);
  };
  sim::RunSummary summary;
  const auto t0 = std::chrono::steady_clock::now();
  if (!sim::simulate_run(scenario, setup, options, summary, error)) {
    std::fprintf(stderr, "rhpos simulate: %s\n", error.c_str());
    return kExitUserError;
  }
  const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("scenario %s, seed %llu, %.1f s simulated in %.2f s (%.1fx real time)\n", scenario.name.c_str(),
              static_cast<unsigned long long>(seed), summary.duration_s, elapsed_s,
              elapsed_s > 0 ? summary.duration_s / elapsed_s : 0.0);
  for (const auto& u : summary.units)
    std::printf("  unit %-8s port %5d: %llu packets, %llu returns\n", u.name.c_str(), u.port,
                static_cast<unsigned long long>(u.packets), static_cast<unsigned long long>(u.returns));
  std::printf("  INS: %llu sentences; truth: %llu rows\n", static_cast<unsigned long long>(summary.ins_sentences),
              static_cast<unsigned long long>(summary.truth_rows));
  if (live)
    std::printf("  live: %llu UDP send errors, %llu sentences not taken by the pty\n",
                static_cast<unsigned long long>(summary.udp_send_errors),
                static_cast<unsigned long long>(summary.pty_dropped));
  if (!options.out_dir.empty()) std::printf("run folder: %s\n", options.out_dir.c_str());
  return kExitOk;
}

rhpos::tool::Registration reg({"simulate",
                               "simulate SCENARIO|random --out RUN_DIR [--seed N] [--config FILE] [--live] [--pty-link PATH] "
                               "[--duration S] [--set KEY=VALUE]... [--scenario-file FILE] [--list]",
                               "the simulated roadheader: a recorded-run folder, or live UDP and a pseudo-terminal",
                               &run});

}  // namespace
