#include "tools/replay/sweep.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <unistd.h>

#include "config/json.hpp"
#include "config/loader.hpp"
#include "tools/replay/replay.hpp"
#include "tools/simulator/run.hpp"
#include "tools/simulator/scenario.hpp"

namespace rhpos::replay {

namespace {

std::string num(double v, int decimals = 4) {
  if (!std::isfinite(v)) return "null";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

/// Nearest-rank percentile of sorted values.
double rank(const std::vector<double>& sorted, double q) {
  const auto k = static_cast<size_t>(std::ceil(q * static_cast<double>(sorted.size())));
  return sorted[std::min(sorted.size() - 1, k == 0 ? 0 : k - 1)];
}

}  // namespace

std::vector<SweepFigure> summarize_worlds(const std::vector<SweepWorld>& worlds) {
  std::vector<SweepFigure> out;
  std::map<std::string, size_t> index;
  std::vector<std::vector<std::pair<double, uint64_t>>> values;
  for (const SweepWorld& w : worlds) {
    if (!w.ok) continue;
    for (const HeadlineFigure& f : w.figures) {
      auto [it, added] = index.emplace(f.name, out.size());
      if (added) {
        SweepFigure s;
        s.name = f.name;
        s.worst_is_max = f.worst_is_max;
        out.push_back(s);
        values.emplace_back();
      }
      if (std::isfinite(f.value)) values[it->second].emplace_back(f.value, w.seed);
    }
  }
  for (size_t i = 0; i < out.size(); ++i) {
    auto& v = values[i];
    SweepFigure& s = out[i];
    s.worlds = static_cast<int>(v.size());
    if (v.empty()) {
      s.median = s.p90 = s.worst = std::nan("");
      continue;
    }
    std::vector<double> sorted;
    for (const auto& [x, seed] : v) sorted.push_back(x);
    std::sort(sorted.begin(), sorted.end());
    const size_t n = sorted.size();
    s.median = n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
    s.p90 = rank(sorted, s.worst_is_max ? 0.9 : 0.1);
    // The worst world; the first seed among equals.
    const auto worst = s.worst_is_max ? std::max_element(v.begin(), v.end(),
                                                         [](const auto& a, const auto& b) { return a.first < b.first; })
                                      : std::min_element(v.begin(), v.end(),
                                                         [](const auto& a, const auto& b) { return a.first < b.first; });
    s.worst = worst->first;
    s.worst_seed = worst->second;
  }
  return out;
}

bool run_sweep(const SweepOptions& o, SweepResult& out, std::string& error) {
  namespace fs = std::filesystem;
  out = {};
  out.scenario = o.scenario;
  if (o.worlds < 1) {
    error = "the number of worlds is " + std::to_string(o.worlds) + ", expected at least 1";
    return false;
  }
  const bool random = o.scenario == "random";
  sim::Scenario base;
  if (!random && !sim::make_scenario(o.scenario, base, error)) return false;
  if (random && !o.assignments.empty()) {
    error = "--set " + o.assignments.front() + ": the random scenario draws its parameters from each seed; expected "
            "another scenario (--scenario NAME)";
    return false;
  }
  for (const std::string& a : o.assignments)
    if (!base.params.set_assignment(a, error)) {
      error = "--set " + a + ": " + error;
      return false;
    }
  if (!random && o.seconds > 0 && !base.params.set("duration_s", num(o.seconds, 3), error)) {
    error = "--seconds: " + error;
    return false;
  }
  out.seconds = random ? (o.seconds > 0 ? o.seconds : 60.0) : base.params.get("duration_s");
  const std::string rig_path = o.rig_path.empty() ? sim::default_rig_path() : o.rig_path;
  const config::LoadResult rig = config::load_config_file(rig_path);
  if (!rig.ok()) {
    error = config::format_errors(rig.errors, rig_path);
    return false;
  }
  const fs::path dir(o.out_dir);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    error = "cannot create " + dir.string() + ": " + ec.message();
    return false;
  }
  // Worlds not kept live in a temporary folder under DIR, removed after each is scored.
  const fs::path tmp = dir / (".sweep-tmp-" + std::to_string(::getpid()));
  auto say = [&](const std::string& line) {
    if (o.progress) o.progress(line);
  };
  auto advance = [&](double worlds_done) {
    if (o.on_progress) o.on_progress(worlds_done, o.worlds);
  };
  for (int i = 0; i < o.worlds; ++i) {
    SweepWorld w;
    w.seed = o.first_seed + static_cast<uint64_t>(i);
    const auto t0 = std::chrono::steady_clock::now();
    const fs::path world = o.keep ? dir / ("world-" + std::to_string(w.seed)) : tmp / ("world-" + std::to_string(w.seed));
    fs::remove_all(world, ec);
    const std::string prefix = "world " + std::to_string(i + 1) + "/" + std::to_string(o.worlds) + " (seed " +
                               std::to_string(w.seed) + "): ";
    auto fail = [&](const std::string& what) {
      w.error = what;
      say(prefix + "failed: " + what);
    };
    sim::Scenario sc = base;
    config::Config world_config = rig.config;
    sim::SimulationSetup setup;
    std::string e;
    say(prefix + "simulating " + num(out.seconds, 1) + " s of " + o.scenario);
    // A random world draws its scenario and its commissioned configuration from the seed.
    if (random && !sim::make_random_scenario(w.seed, out.seconds, rig.config, sc, world_config, e)) {
      fail("random world: " + e);
    } else if (!sim::build_setup(sc, world_config, w.seed, setup, e)) {
      fail("simulation set-up: " + e);
    } else {
      sim::RunOptions ro;
      ro.out_dir = (world / "run").string();
      ro.seed = w.seed;
      ro.rig_source = rig_path;
      sim::RunSummary rs;
      if (!sim::simulate_run(sc, setup, ro, rs, e)) {
        fail("simulation: " + e);
      } else {
        advance(i + 1.0 / 3);
        say(prefix + "replaying");
        ReplayOptions rep;
        rep.run_dir = ro.out_dir;
        rep.out_dir = (world / "replay").string();
        rep.mode = o.mode;
        rep.perception = o.perception;
        ReplaySummary summary;
        if (!run_replay(rep, summary, e)) {
          fail("replay: " + e);
        } else {
          advance(i + 2.0 / 3);
          say(prefix + "evaluating");
          Evaluation ev;
          if (!evaluate_replay(rep.run_dir, rep.out_dir, EvaluationOptions{}, ev, e)) {
            fail("evaluation: " + e);
          } else {
            w.ok = true;
            w.figures = headline_figures(ev);
            // Rig health: on worlds whose rig is as configured, any unit flagged moved is a false alarm.
            w.figures.push_back({"units_flagged_moved",
                                 static_cast<double>(summary.perception_counters.units_flagged_moved), true});
            w.figures.push_back({"fixes_units_disagree",
                                 static_cast<double>(summary.perception_counters.fixes_units_disagree), true});
            w.figures.push_back({"targets_flagged_disturbed",
                                 static_cast<double>(summary.counters.targets_flagged_disturbed), true});
            if (o.keep) {
              std::ofstream js(world / "evaluation.json");
              js << evaluation_json(ev);
            }
          }
        }
      }
    }
    if (!o.keep) fs::remove_all(world, ec);
    w.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (w.ok) say(prefix + "done in " + num(w.wall_s, 1) + " s");
    out.failed += !w.ok;
    out.worlds.push_back(std::move(w));
    advance(i + 1);
  }
  if (!o.keep) fs::remove_all(tmp, ec);
  out.figures = summarize_worlds(out.worlds);
  const fs::path csv = dir / "worlds.csv";
  std::ofstream f(csv);
  if (!f) {
    error = "cannot write " + csv.string();
    return false;
  }
  f << sweep_worlds_csv(out);
  return true;
}

std::string sweep_json(const SweepResult& r) {
  json::Value seeds = json::Value::array(), figures = json::Value::object();
  for (const auto& w : r.worlds) seeds.push_back(w.seed);
  for (const SweepFigure& f : r.figures)
    figures[f.name] = {{"median", json::rounded(f.median, 6)},
                       {"p90", json::rounded(f.p90, 6)},
                       {"worst", json::rounded(f.worst, 6)},
                       {"worst_seed", f.worst_seed},
                       {"worst_is", f.worst_is_max ? "max" : "min"},
                       {"worlds", f.worlds}};
  const json::Value j = {{"scenario", r.scenario},
                         {"seconds", json::rounded(r.seconds, 3)},
                         {"worlds", r.worlds.size()},
                         {"failed", r.failed},
                         {"seeds", seeds},
                         {"figures", figures}};
  return json::dump(j, 2) + "\n";
}

std::string sweep_worlds_csv(const SweepResult& r) {
  std::vector<std::string> names;
  for (const SweepFigure& f : r.figures) names.push_back(f.name);
  std::string o = "seed,ok,wall_s";
  for (const auto& n : names) o += "," + n;
  o += ",error\n";
  for (const SweepWorld& w : r.worlds) {
    o += std::to_string(w.seed) + "," + (w.ok ? "1" : "0") + "," + num(w.wall_s, 2);
    for (const auto& n : names) {
      const auto it = std::find_if(w.figures.begin(), w.figures.end(), [&](const auto& f) { return f.name == n; });
      o += ',';
      if (it != w.figures.end()) o += num(it->value, 6);
    }
    std::string err = w.error;
    std::replace(err.begin(), err.end(), '"', '\'');
    std::replace(err.begin(), err.end(), '\n', ' ');
    o += ",\"" + err + "\"\n";
  }
  return o;
}

std::string sweep_text(const SweepResult& r) {
  std::ostringstream o;
  o << "sweep of " << r.worlds.size() << " worlds, scenario " << r.scenario << ", " << num(r.seconds, 1)
    << " s each; " << r.failed << " failed\n"
    << "worst = max for error-like figures, min for rates (marked min); p90 = the value 90 % of the worlds are "
       "at least as good as\n\n";
  char line[256];
  std::snprintf(line, sizeof line, "%-34s %12s %12s %12s %6s %10s\n", "figure", "median", "p90", "worst", "is",
                "worst seed");
  o << line;
  for (const SweepFigure& f : r.figures) {
    std::snprintf(line, sizeof line, "%-34s %12s %12s %12s %6s %10llu\n", f.name.c_str(), num(f.median).c_str(),
                  num(f.p90).c_str(), num(f.worst).c_str(), f.worst_is_max ? "max" : "min",
                  static_cast<unsigned long long>(f.worst_seed));
    o << line;
  }
  for (const SweepWorld& w : r.worlds)
    if (!w.ok) o << "seed " << w.seed << ": " << w.error << "\n";
  return o.str();
}

}  // namespace rhpos::replay
