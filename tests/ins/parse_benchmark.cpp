// INS parsing throughput: framing + envelope + field parsing + counting, as the serial reader does
// it. The "x_realtime_200Hz" counter is sentences per second divided by 200 (the fastest INS rate
// we configure), i.e. how many times real time one core keeps up with.
#include <benchmark/benchmark.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/ins/gpfpd.hpp"
#include "drivers/ins/line_framer.hpp"
#include "drivers/ins/sentence_decoder.hpp"

namespace {

using namespace rhpos::ins;

std::string gpfpd_stream(int sentences, bool with_imu) {
  std::string out;
  for (int i = 0; i < sentences; ++i) {
    rhpos::fusion::InsSample s;
    s.gps_time_s = 183245.25 + i * 0.005;
    s.has_attitude = s.has_position = s.has_velocity = true;
    s.heading_deg = 270.132 + i * 1e-3;
    s.pitch_deg = 0.021;
    s.roll_deg = 0.251;
    s.latitude_deg = 34.2641234 + i * 1e-9;
    s.longitude_deg = 108.9412345;
    s.altitude_m = 412.35;
    s.ve_mps = 0.001;
    s.vn_mps = -0.002;
    s.mode = rhpos::fusion::InsMode::kPureInertial;
    out += format_gpfpd(s, 2345) + "\r\n";
    if (with_imu) {
      rhpos::fusion::ImuSample m;
      m.gps_time_s = s.gps_time_s;
      m.gyro_dps[2] = 0.0123 * i;
      m.accel_g[2] = 1.000321;
      m.temperature_c = 41.5;
      out += format_gtimu(m, 2345) + "\r\n";
    }
  }
  return out;
}

void run_stream(benchmark::State& state, const std::string& bytes, const DecoderOptions& options) {
  SentenceDecoder decoder(options);
  LineFramer framer;
  framer.set_skip_comment_lines(true);
  uint64_t sentences = 0, used = 0;
  for (auto _ : state) {
    framer.feed(bytes, [&](std::string_view line, LineFlaw flaw) {
      const Decoded& d = decoder.decode(line, 1.0, flaw);
      used += d.outcome == Outcome::kUsed;
      ++sentences;
    });
  }
  benchmark::DoNotOptimize(used);
  if (used == 0) state.SkipWithError("nothing decoded");
  state.SetItemsProcessed(static_cast<int64_t>(sentences));
  state.SetBytesProcessed(static_cast<int64_t>(bytes.size() * state.iterations()));
  state.counters["x_realtime_200Hz"] = benchmark::Counter(static_cast<double>(sentences) / 200.0, benchmark::Counter::kIsRate);
}

void BM_GpfpdStream(benchmark::State& state) { run_stream(state, gpfpd_stream(1000, false), DecoderOptions{}); }
BENCHMARK(BM_GpfpdStream);

void BM_GpfpdWithGtimuStream(benchmark::State& state) { run_stream(state, gpfpd_stream(500, true), DecoderOptions{}); }
BENCHMARK(BM_GpfpdWithGtimuStream);

void BM_OxtsRst39Capture(benchmark::State& state) {
  std::ifstream in(std::string(RHPOS_REAL_DATA_DIR) + "/oxts_rst39.nmea.log", std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  if (s.str().empty()) {
    state.SkipWithError("oxts_rst39.nmea.log not found");
    return;
  }
  run_stream(state, s.str(), DecoderOptions{});
}
BENCHMARK(BM_OxtsRst39Capture);

}  // namespace

BENCHMARK_MAIN();
