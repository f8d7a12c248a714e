// ESKF costs: one predict + one update of the 12-state filter and of full mode's 15-state filter
// (the target is <= 5 us), a delayed fix carried forward over 100 ms of INS steps, and one strapdown
// step.
#include <benchmark/benchmark.h>

#include "fusion/delayed_fix_filter.hpp"
#include "fusion/ins_error_eskf.hpp"
#include "fusion/position_eskf.hpp"
#include "fusion/strapdown.hpp"

namespace {

using namespace rhpos::fusion;

void BM_PredictUpdate(benchmark::State& state) {
  PositionEskf f;
  const Eigen::Matrix3d R = 4e-4 * Eigen::Matrix3d::Identity();
  Eigen::Vector3d z(0.01, -0.02, 0.005);
  for (auto _ : state) {
    f.predict(0.01);
    const FixUpdate u = f.update(z, R, 0.0);
    benchmark::DoNotOptimize(u);
    z.x() = -z.x();
  }
}
BENCHMARK(BM_PredictUpdate);

void BM_PredictUpdateWithAttitude(benchmark::State& state) {
  InsErrorEskf f;
  const Eigen::Matrix3d R = 4e-4 * Eigen::Matrix3d::Identity();
  const Eigen::Vector3d los(0.1, -6.0, 0.8);
  Eigen::Vector3d z(0.01, -0.02, 0.005);
  for (auto _ : state) {
    f.predict(0.01);
    const FixUpdate u = f.update(z, R, 0.0, los);
    benchmark::DoNotOptimize(u);
    z.x() = -z.x();
  }
}
BENCHMARK(BM_PredictUpdateWithAttitude);

void BM_Predict(benchmark::State& state) {
  PositionEskf f;
  for (auto _ : state) {
    f.predict(0.01);
    benchmark::DoNotOptimize(f.x().data());
  }
}
BENCHMARK(BM_Predict);

void BM_DelayedFix100ms(benchmark::State& state) {
  DelayedFixFilter f;
  double t = 0;
  const Eigen::Matrix3d R = 4e-4 * Eigen::Matrix3d::Identity();
  for (int i = 0; i < 100; ++i) f.advance_to(t += 0.01);
  for (auto _ : state) {
    for (int i = 0; i < 10; ++i) f.advance_to(t += 0.01);
    const DelayedFixResult r = f.apply_fix(t - 0.1, Eigen::Vector3d(0.01, 0, 0), R, 0.0);
    benchmark::DoNotOptimize(r);
  }
  state.SetLabel("10 INS steps + one fix 100 ms late");
}
BENCHMARK(BM_DelayedFix100ms);

void BM_DelayedFixWithAttitude100ms(benchmark::State& state) {
  DelayedInsErrorFilter f;
  double t = 0;
  const Eigen::Matrix3d R = 4e-4 * Eigen::Matrix3d::Identity();
  for (int i = 0; i < 100; ++i) f.advance_to(t += 0.01);
  for (auto _ : state) {
    for (int i = 0; i < 10; ++i) f.advance_to(t += 0.01);
    const DelayedFixResult r = f.apply_fix(t - 0.1, Eigen::Vector3d(0.01, 0, 0), R, 0.0, Eigen::Vector3d(0, -6, 0.8));
    benchmark::DoNotOptimize(r);
  }
  state.SetLabel("15 states: 10 INS steps + one fix 100 ms late");
}
BENCHMARK(BM_DelayedFixWithAttitude100ms);

void BM_StrapdownStep(benchmark::State& state) {
  StrapdownFilter f(FilterParams{}, Eigen::Matrix3d::Identity(), 34.0, 400.0);
  f.initialise(0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity());
  double t = 0;
  for (auto _ : state) {
    f.propagate(t += 0.01, Eigen::Vector3d(1e-5, 2e-5, 3e-5), Eigen::Vector3d(0.01, 0.02, 9.79));
    benchmark::DoNotOptimize(f.p_T_I_m().data());
  }
}
BENCHMARK(BM_StrapdownStep);

}  // namespace

BENCHMARK_MAIN();
