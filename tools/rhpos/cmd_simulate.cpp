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

cli::Spec spec() {
  cli::Spec s;
  s.summary = "the simulated roadheader: a recorded-run folder, or live UDP and a pseudo-terminal";
  s.description =
      "Simulates the roadheader in its tunnel: the three LiDAR units' packets, the INS sentences and the truth. "
      "With --out it writes a recorded-run folder (lidar.pcap, ins.log, config.yaml, truth.csv, manifest.yaml; "
      "formats.md) as fast as it can; with --live it plays the run in real time, UDP to 127.0.0.1 on each unit's "
      "port and the INS into a pseudo-terminal, for rhposd. SCENARIO is one of the paper's scenarios or random, a "
      "whole world drawn from --seed (random-worlds.md).";
  std::string names;
  for (const auto& n : sim::scenario_names()) names += n + ", ";
  s.positionals = {{"SCENARIO", names + "or random"}};
  s.options = {
      {.name = "out", .arg = "RUN_DIR", .help = "write the recorded-run folder here",
       .default_text = "none; required unless --live"},
      {.name = "seed", .arg = "N", .help = "random seed (noise, and the whole world for random)", .default_value = "1"},
      {.name = "config", .arg = "FILE", .help = "rig configuration the simulator starts from",
       .default_text = "config/ebz200s-paper-rig.yaml in the current folder, else the paper rig built in"},
      {.name = "live", .help = "play in real time: UDP to 127.0.0.1 and the INS into a pseudo-terminal"},
      {.name = "pty-link", .arg = "PATH", .help = "live: also make PATH a symlink to the pseudo-terminal"},
      {.name = "duration", .arg = "S", .help = "seconds to simulate",
       .default_text = "the scenario's duration_s (60 for random)"},
      {.name = "set", .arg = "KEY=VALUE", .help = "override a scenario parameter (--list shows them)",
       .repeatable = true},
      {.name = "scenario-file", .arg = "FILE", .help = "scenario parameters from a YAML file"},
      {.name = "list", .help = "print the scenario's parameters with their values and meanings, and exit"},
      tool::quiet_option()};
  s.examples = {"rhpos simulate s-curve --out RUN --seed 1", "rhpos simulate random --seed 7 --out RUN --duration 30",
                "rhpos simulate s-curve --live --pty-link /tmp/ins.pty --duration 60"};
  return s;
}

int run(const cli::Parsed& args) {
  using tool::kExitOk, tool::kExitUsage, tool::kExitUserError;
  uint64_t seed = 0;
  {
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
  for (const auto& value : args.all("set")) {
    if (!scenario.params.set_assignment(value, error)) {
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
  cli::Progress progress(live ? "simulate (live)" : "simulate", setup.duration_s, "s simulated", args.has("quiet"));
  options.on_progress = [&](double done_s, double) { progress.update(done_s); };
  sim::RunSummary summary;
  const auto t0 = std::chrono::steady_clock::now();
  const bool ok = sim::simulate_run(scenario, setup, options, summary, error);
  progress.finish();
  if (!ok) {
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
  for (const auto& f : summary.files) cli::print_wrote(f);
  return kExitOk;
}

const tool::Registration reg("simulate", spec(), &run);

}  // namespace
