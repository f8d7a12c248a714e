/// rhpos bench-latency: the daemon's pipeline (daemon/pipeline.hpp, the threads rhposd runs) fed by
/// `rhpos simulate SCENARIO --live` in a child process, at full sensor rate. Measures, per frame (the
/// revolution of the first unit completes a frame, with the other units' latest revolutions), the
/// time from the receive stamp of that revolution's last UDP packet to the publication of the pose
/// that includes the frame's fix (the Modbus server reads the published pose for every request, so
/// that is when it is in the registers); and the pipeline's CPU use and peak RSS while it runs.

#include <signal.h>
#include <sys/resource.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "config/loader.hpp"
#include "config/logging.hpp"
#include "daemon/heartbeat.hpp"
#include "daemon/pipeline.hpp"
#include "tools/rhpos/command.hpp"
#include "config/clock.hpp"

namespace {

using namespace rhpos;

double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

/// Peak resident set of this process, MB (VmHWM).
double peak_rss_mb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::strtod(line.c_str() + 6, nullptr) / 1024.0;
  return 0;
}

rhpos::cli::Spec spec() {
  rhpos::cli::Spec s;
  s.summary = "last UDP packet of a revolution to the new pose: p50/p99/max latency, CPU, RSS";
  s.description =
      "Runs the daemon's pipeline in-process, fed by 'rhpos simulate SCENARIO --live' in a child at full sensor "
      "rate, and measures per frame the time from the receive stamp of the revolution's last UDP packet to the "
      "publication of the pose that includes its fix, after a 5 s warm-up; also the pipeline's CPU use and peak "
      "RSS. Needs the configured ports free (stop rhposd). The figures go to stdout.";
  s.options = {
      {.name = "config", .arg = "FILE", .help = "the rig configuration", .default_value = "config/ebz200s-paper-rig.yaml"},
      {.name = "revolutions", .arg = "N", .help = "frames to measure after the warm-up", .default_value = "1000"},
      {.name = "scenario", .arg = "NAME", .help = "the simulator scenario played live", .default_value = "s-curve"},
      {.name = "ins-rate", .arg = "HZ", .help = "INS output rate, 1-1000 Hz (raises the baud rate to fit)",
       .default_text = "the configuration's ins.expected_rate_hz"},
      {.name = "json", .arg = "FILE", .help = "also write the figures as JSON"},
      rhpos::tool::quiet_option()};
  s.examples = {"rhpos bench-latency --revolutions 600 --ins-rate 200 --json bench.json"};
  return s;
}

int run(const rhpos::cli::Parsed& args) {
  using namespace rhpos::tool;
  const std::string config_path = args.get("config");
  const std::string scenario = args.get("scenario");
  const long want = std::strtol(args.get("revolutions").c_str(), nullptr, 10);
  if (want < 1) {
    std::fprintf(stderr, "rhpos bench-latency: --revolutions: expected a positive integer\n");
    return kExitUsage;
  }
  const double ins_rate_hz = std::strtod(args.get("ins-rate").c_str(), nullptr);
  if (args.has("ins-rate") && !(ins_rate_hz >= 1 && ins_rate_hz <= 1000)) {
    std::fprintf(stderr, "rhpos bench-latency: --ins-rate: expected a rate from 1 to 1000 Hz\n");
    return kExitUsage;
  }
  auto loaded = config::load_config_file(config_path);
  if (!loaded.ok()) {
    std::fprintf(stderr, "rhpos bench-latency: %s", config::format_errors(loaded.errors, config_path).c_str());
    return kExitUserError;
  }
  config::Config cfg = loaded.config;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("rhpos-bench-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  cfg.ins.device = (dir / "ins.pty").string();
  cfg.outputs.modbus.port = 20000 + getpid() % 20000;  // a free port, away from a running rhposd
  cfg.outputs.can.interface.clear();
  cfg.outputs.can.pcap_path.clear();
  if (ins_rate_hz > 0) {
    cfg.ins.expected_rate_hz = ins_rate_hz;
    cfg.ins.baud = std::max(cfg.ins.baud, ins_rate_hz > 100 ? 921600 : 460800);  // room for $GPFPD + $GTIMU
  }
  cfg.logging.level = "warn";
  logging::set_level("warn");
  const std::string sim_config = (dir / "config.yaml").string();
  std::ofstream(sim_config) << config::dump_config(cfg);

  // The simulator plays the run live: UDP to 127.0.0.1 on the units' ports, INS into a pty.
  const int units = static_cast<int>(cfg.lidar.units.size());
  // Frames come at the first unit's 10 Hz; the target is seen in nearly all of them.
  const double duration_s = 10.0 + static_cast<double>(want) / 10.0 * 1.3;
  char self[4096] = {};
  if (readlink("/proc/self/exe", self, sizeof(self) - 1) <= 0) {
    std::fprintf(stderr, "rhpos bench-latency: cannot find its own executable\n");
    return kExitUserError;
  }
  const std::string duration = std::to_string(static_cast<int>(duration_s));
  const std::string ins_rate_set = "ins_rate_hz=" + std::to_string(cfg.ins.expected_rate_hz);
  const pid_t sim = fork();
  if (sim == 0) {
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, 1);
    execl(self, self, "simulate", scenario.c_str(), "--live", "--config", sim_config.c_str(), "--pty-link",
          cfg.ins.device.c_str(), "--duration", duration.c_str(), "--set", ins_rate_set.c_str(),
          "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  for (int i = 0; i < 200 && !std::filesystem::exists(cfg.ins.device); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));

  daemon::Pipeline pipeline(cfg);
  std::string error;
  if (!pipeline.start(error)) {
    kill(sim, SIGTERM);
    waitpid(sim, nullptr, 0);
    std::fprintf(stderr, "rhpos bench-latency: %s\n", error.c_str());
    return kExitUserError;
  }
  std::printf("bench-latency: %s live, %d unit(s), waiting for %ld revolutions after warm-up...\n",
              scenario.c_str(), units, want);
  std::fflush(stdout);
  // Warm-up: the filter converges and buffers grow; then the measurement window starts.
  const int64_t warm_until = clock::monotonic_ns() + 5'000'000'000;
  int status = 0;
  bool sim_done = false;
  while (clock::monotonic_ns() < warm_until && !(sim_done = waitpid(sim, &status, WNOHANG) == sim))
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  // The window starts empty (a record racing with the reset may be lost: one of a thousand).
  pipeline.reset_latency();
  const uint64_t n0 = 0;
  const daemon::Health h0 = pipeline.health();
  const double cpu0 = cpu_seconds();
  const int64_t t0 = clock::monotonic_ns();
  rhpos::cli::Progress progress("bench-latency", static_cast<double>(want), "frames measured", args.has("quiet"));
  while (!sim_done && pipeline.latency().count() - n0 < static_cast<uint64_t>(want)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    progress.update(static_cast<double>(pipeline.latency().count() - n0));
    sim_done = waitpid(sim, &status, WNOHANG) == sim;
  }
  progress.finish();
  const double wall_s = static_cast<double>(clock::monotonic_ns() - t0) * 1e-9;
  const double cpu_s = cpu_seconds() - cpu0;
  const daemon::Health h1 = pipeline.health();
  pipeline.stop();
  if (!sim_done) {
    kill(sim, SIGTERM);
    waitpid(sim, nullptr, 0);
  }
  std::filesystem::remove_all(dir);

  const auto& lat = pipeline.latency();
  const uint64_t n = lat.count();
  uint64_t packets = 0;
  for (size_t i = 0; i < h1.units.size(); ++i) packets += h1.units[i].packets - h0.units[i].packets;
  const double ins_hz = static_cast<double>(h1.ins_samples - h0.ins_samples) / wall_s;
  const double p50 = static_cast<double>(lat.quantile_ns(0.50)) * 1e-6;
  const double p99 = static_cast<double>(lat.quantile_ns(0.99)) * 1e-6;
  const double max = static_cast<double>(lat.max_ns()) * 1e-6;
  const double cpu_pct = 100.0 * cpu_s / wall_s;
  const double rss = peak_rss_mb();
  std::printf("frames measured: %llu (each completed by a revolution of the first unit, with a fix)\n",
              static_cast<unsigned long long>(n - n0));
  std::printf("latency last packet -> pose published: p50 %.2f ms, p99 %.2f ms, max %.2f ms (target p99 <= 5 ms)\n",
              p50, p99, max);
  std::printf("input over the window: %.0f packets/s (all units), INS %.1f Hz\n",
              static_cast<double>(packets) / wall_s, ins_hz);
  std::printf("pipeline CPU: %.1f %% of one core over %.1f s; peak RSS %.1f MB\n", cpu_pct, wall_s, rss);
  if (args.has("json")) {
    std::ofstream j(args.get("json"));
    j << "{\"revolutions\":" << (n - n0) << ",\"p50_ms\":" << p50 << ",\"p99_ms\":" << p99 << ",\"max_ms\":" << max
      << ",\"packets_per_s\":" << static_cast<double>(packets) / wall_s << ",\"ins_rate_hz\":" << ins_hz
      << ",\"cpu_percent_one_core\":" << cpu_pct << ",\"peak_rss_mb\":" << rss << ",\"window_s\":" << wall_s
      << "}\n";
    j.close();
    if (!j) {
      std::fprintf(stderr, "rhpos bench-latency: cannot write the JSON file %s\n", args.get("json").c_str());
      return kExitUserError;
    }
    rhpos::cli::print_wrote(args.get("json"));
  }
  if (n - n0 < static_cast<uint64_t>(want)) {
    std::fprintf(stderr, "rhpos bench-latency: the run ended after %llu of %ld revolutions (is the machine loaded?)\n",
                 static_cast<unsigned long long>(n - n0), want);
    return kExitUserError;
  }
  return kExitOk;
}

const rhpos::tool::Registration reg("bench-latency", spec(), &run);

}  // namespace
