/// Extraction time per three-unit frame (~86,000 points) on one core, both modes, with clutter.
/// Reports median and p99 per frame as counters (ms): `cpu_*` from the thread's CPU clock (the time
/// on one core, whatever else the machine runs), `wall_*` from the steady clock.
/// Run: build-*/tests/perception/perception_benchmark

#include <algorithm>
#include <chrono>
#include <ctime>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "perception/target_extraction.hpp"
#include "tests/perception/synthetic_rig.hpp"

namespace {

using namespace rhpos::perception;

struct Frames {
  std::vector<testing::SyntheticRig> rigs;
  std::vector<testing::SyntheticFrame> frames;
  std::vector<Eigen::Vector3d> truth;
};

const Frames& frames() {
  static const Frames f = [] {
    Frames out;
    std::mt19937_64 rng(2024);
    for (double d : {3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0}) {
      auto rig = testing::SyntheticRig::paper_rig(d);
      rig.people.push_back({0.9, 1.5, 0.22, rig.floor_z_m, rig.floor_z_m + 1.62});
      rig.spheres.push_back({{0.9, 1.5, rig.floor_z_m + 1.72}, 0.14, 0.0});
      rig.ducts.push_back({-rig.half_width_m + 0.45, rig.roof_z_m - 0.45, 0.4});
      rig.body.yaw_deg = 5.0 * (d - 6.0);
      out.rigs.push_back(rig);
    }
    out.frames.resize(out.rigs.size());
    for (size_t i = 0; i < out.rigs.size(); ++i) {
      testing::make_frame(out.rigs[i], 0, rng, out.frames[i]);
      out.truth.push_back(out.rigs[i].target_c_B(out.frames[i].t_s));
    }
    // The frames' spans point into their own revolutions vectors; rebind after the copies.
    for (auto& fr : out.frames) {
      for (size_t u = 0; u < fr.scans.size(); ++u) fr.scans[u].revolution = &fr.revolutions[u];
      fr.frame.units = fr.scans;
    }
    return out;
  }();
  return f;
}

void run(benchmark::State& state, PerceptionMode mode, bool predicted) {
  const Frames& f = frames();
  TargetParams params;
  params.mode = mode;
  params.body_mask_count = 1;
  params.body_mask[0] = {{-1.4, -5.2, -1.0}, {1.4, 5.2, 0.85}};
  ExtractionWorkspace ws;
  TargetFix fix;
  std::vector<double> ms, cpu_ms;
  ms.reserve(1 << 16);
  cpu_ms.reserve(1 << 16);
  auto cpu_now = [] {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  };
  size_t i = 0, points = 0, fixes = 0;
  for (auto _ : state) {
    TargetFrame frame = f.frames[i % f.frames.size()].frame;
    if (predicted) frame.predicted_c_B_m = f.truth[i % f.frames.size()];
    const double c0 = cpu_now();
    const auto t0 = std::chrono::steady_clock::now();
    extract_target(frame, TargetModel{}, params, ws, fix);
    const auto t1 = std::chrono::steady_clock::now();
    cpu_ms.push_back(1e3 * (cpu_now() - c0));
    const double s = std::chrono::duration<double>(t1 - t0).count();
    state.SetIterationTime(s);
    ms.push_back(1e3 * s);
    points += static_cast<size_t>(ws.stats.input_points);
    fixes += fix.valid;
    benchmark::DoNotOptimize(fix.c_B_m);
    ++i;
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu_ms.begin(), cpu_ms.end());
  if (!ms.empty()) {
    state.counters["cpu_median_ms"] = cpu_ms[cpu_ms.size() / 2];
    state.counters["cpu_p99_ms"] = cpu_ms[std::min(cpu_ms.size() - 1, cpu_ms.size() * 99 / 100)];
    state.counters["wall_median_ms"] = ms[ms.size() / 2];
    state.counters["wall_p99_ms"] = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
    state.counters["points_per_frame"] = static_cast<double>(points) / static_cast<double>(ms.size());
    state.counters["fix_rate"] = static_cast<double>(fixes) / static_cast<double>(ms.size());
  }
}

void BM_ExtractRefined(benchmark::State& s) { run(s, PerceptionMode::kRefined, false); }
void BM_ExtractRefinedTracked(benchmark::State& s) { run(s, PerceptionMode::kRefined, true); }
void BM_ExtractPaper(benchmark::State& s) { run(s, PerceptionMode::kPaper, false); }

BENCHMARK(BM_ExtractRefined)->UseManualTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_ExtractRefinedTracked)->UseManualTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_ExtractPaper)->UseManualTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
