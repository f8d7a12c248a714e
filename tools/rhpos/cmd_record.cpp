/// rhpos record: the black box. Records the live inputs of a rig (every configured LiDAR unit's UDP
/// packets, every INS sentence) into a recorded-run folder (formats.md) that `rhpos replay` reads:
/// lidar.pcap (capture time = receive time), ins.log (`<s>.<us> <sentence>`), config.yaml (the
/// resolved configuration), manifest.yaml. Both clocks are CLOCK_MONOTONIC, as in the daemon.
/// It opens the same ports and device as rhposd: stop the daemon while recording.

#include <poll.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "config/loader.hpp"
#include "config/logging.hpp"
#include "daemon/signals.hpp"
#include "drivers/ins/ins_log.hpp"
#include "drivers/ins/serial_reader.hpp"
#include "drivers/lidar/pcap.hpp"
#include "drivers/lidar/udp_receiver.hpp"
#include "tools/rhpos/command.hpp"

#include "rhpos_version.hpp"
#include "config/clock.hpp"

namespace {

using namespace rhpos;

rhpos::cli::Spec spec() {
  rhpos::cli::Spec s;
  s.summary = "records the live LiDAR packets and INS sentences as a recorded-run folder";
  s.description =
      "The black box: records every configured LiDAR unit's UDP packets and every INS sentence into a "
      "recorded-run folder (lidar.pcap, ins.log, config.yaml, manifest.yaml; formats.md) that rhpos replay reads. "
      "It opens the same ports and device as rhposd: stop the daemon while recording. Ctrl-C ends it.";
  s.options = {
      {.name = "out", .arg = "RUN_DIR", .help = "the run folder (created; must not hold a recording)", .required = true},
      {.name = "config", .arg = "FILE", .help = "the rig configuration", .default_value = "/etc/rhpos/rhposd.yaml"},
      {.name = "duration", .arg = "S", .help = "stop after this many seconds", .default_text = "until Ctrl-C"},
      rhpos::tool::quiet_option()};
  s.examples = {"rhpos record --out /var/lib/rhpos/run-1 --duration 600"};
  return s;
}

int run(const rhpos::cli::Parsed& args) {
  using namespace rhpos::tool;
  double duration_s = 0;
  if (args.has("duration")) {
    char* end = nullptr;
    const std::string d = args.get("duration");
    duration_s = std::strtod(d.c_str(), &end);
    if (!end || *end || !(duration_s > 0)) {
      std::fprintf(stderr, "rhpos record: --duration: found '%s', expected seconds > 0\n", d.c_str());
      return kExitUsage;
    }
  }
  const std::string config_path = args.get("config");
  const auto loaded = config::load_config_file(config_path);
  if (!loaded.ok()) {
    std::fprintf(stderr, "rhpos record: %zu error(s) in %s:\n%s", loaded.errors.size(), config_path.c_str(),
                 config::format_errors(loaded.errors, config_path).c_str());
    return kExitUserError;
  }
  const config::Config& cfg = loaded.config;
  const std::filesystem::path out = args.get("out");
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec || !std::filesystem::is_directory(out)) {
    std::fprintf(stderr, "rhpos record: cannot create the run folder %s: %s\n", out.c_str(), ec.message().c_str());
    return kExitUserError;
  }
  if (std::filesystem::exists(out / "lidar.pcap") || std::filesystem::exists(out / "ins.log")) {
    std::fprintf(stderr, "rhpos record: %s already holds a recording; choose an empty folder\n", out.c_str());
    return kExitUserError;
  }

  // Before any thread: SIGINT/SIGTERM end the recording through the signalfd.
  daemon::SignalWatcher signals;

  std::vector<std::unique_ptr<lidar::UdpReceiver>> receivers;
  for (const auto& u : cfg.lidar.units) {
    receivers.push_back(std::make_unique<lidar::UdpReceiver>());
    std::string error;
    if (!receivers.back()->open(u.bind_address, u.port, cfg.lidar.receive_buffer_bytes, error) ||
        !receivers.back()->set_source(u.name, u.source_address, u.source_port, error)) {
      std::fprintf(stderr, "rhpos record: LiDAR unit %s: %s\n", u.name.c_str(), error.c_str());
      return kExitUserError;
    }
  }
  lidar::PcapWriter pcap;
  std::string error;
  if (!pcap.open((out / "lidar.pcap").string(), error)) {
    std::fprintf(stderr, "rhpos record: %s\n", error.c_str());
    return kExitUserError;
  }
  std::FILE* ins_log = std::fopen((out / "ins.log").c_str(), "w");
  if (!ins_log) {
    std::fprintf(stderr, "rhpos record: cannot write %s: %s\n", (out / "ins.log").c_str(), std::strerror(errno));
    return kExitUserError;
  }
  {
    std::ofstream c(out / "config.yaml");
    c << "# The configuration of this recording (rhpos record, from " << config_path << ")\n"
      << config::dump_config(cfg);
  }

  std::atomic<bool> stop{false};
  std::atomic<uint64_t> sentences{0};
  ins::SerialReader::Handlers handlers;
  handlers.on_sentence = [&](const ins::Decoded& d, std::string_view line) {
    const std::string text = ins::format_ins_log_line(d.t_s, line);
    std::fputs(text.c_str(), ins_log);
    std::fputc('\n', ins_log);
    sentences.fetch_add(1, std::memory_order_relaxed);
  };
  ins::SerialReader reader(ins::SerialReaderOptions::from_config(cfg.ins, cfg.logging.repeat_interval_s),
                           ins::DecoderOptions::from_config(cfg.ins), std::move(handlers));
  if (!reader.configuration_error().empty()) {
    std::fprintf(stderr, "rhpos record: INS: %s\n", reader.configuration_error().c_str());
    return kExitUserError;
  }
  std::thread ins_thread([&] { reader.run(stop); });

  const double wall_s = clock::unix_s();
  const double t0 = clock::monotonic_s();
  std::printf("recording %zu LiDAR unit(s) and the INS on %s into %s; Ctrl-C ends it\n", receivers.size(),
              cfg.ins.device.c_str(), out.c_str());
  std::fflush(stdout);
  cli::Progress progress("record", duration_s, "s recorded", args.has("quiet"));
  std::vector<uint64_t> packets(receivers.size(), 0);
  std::vector<pollfd> fds;
  for (const auto& r : receivers) fds.push_back({r->fd(), POLLIN, 0});
  fds.push_back({signals.fd(), POLLIN, 0});
  bool write_failed = false;
  while (!stop.load()) {
    poll(fds.data(), fds.size(), 100);
    if (fds.back().revents & POLLIN) {
      if (signals.next() != 0) stop.store(true);
    }
    if (duration_s > 0 && clock::monotonic_s() - t0 >= duration_s) stop.store(true);
    progress.update(clock::monotonic_s() - t0);
    for (size_t u = 0; u < receivers.size(); ++u) {
      if (!(fds[u].revents & POLLIN)) continue;
      for (int got; (got = receivers[u]->receive_batch()) > 0;) {
        for (int i = 0; i < got; ++i) {
          const auto p = receivers[u]->payload(i);
          if (!pcap.write_udp(receivers[u]->receive_time_s(i), lidar::kRecordedSourceIp, lidar::kRecordedDestinationIp,
                              lidar::kRecordedSourcePort,
                              static_cast<uint16_t>(cfg.lidar.units[u].port), p.data(), p.size()))
            write_failed = true;
          ++packets[u];
        }
        if (got < lidar::UdpReceiver::kBatch) break;
      }
    }
  }
  ins_thread.join();
  progress.finish();
  const double t1 = clock::monotonic_s();
  const bool pcap_ok = pcap.close() && !write_failed;
  const bool log_ok = std::fclose(ins_log) == 0;

  std::ofstream m(out / "manifest.yaml");
  m << "# What made this run (formats.md).\n"
    << "tool: rhpos record\n"
    << "version: " << RHPOS_VERSION << "\n"
    << "config: \"" << config_path << "\"\n"
    << "started_unix_s: " << static_cast<long long>(wall_s) << "\n";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6f", t0);
  m << "started_monotonic_s: " << buf << "\n";
  std::snprintf(buf, sizeof(buf), "%.3f", t1 - t0);
  m << "duration_s: " << buf << "\nunits:\n";
  for (size_t u = 0; u < receivers.size(); ++u) {
    const auto c = receivers[u]->counters();
    m << "  - {name: " << cfg.lidar.units[u].name << ", port: " << cfg.lidar.units[u].port
      << ", packets: " << packets[u] << ", kernel_drops: " << c.kernel_drops << "}\n";
  }
  const auto ic = reader.counters();
  m << "ins_sentences: " << sentences.load() << "\nins_device_lost: " << ic.device_lost << "\n"
    << "files: [lidar.pcap, ins.log, config.yaml, manifest.yaml]\n";
  m.close();

  std::printf("recorded %.1f s:", t1 - t0);
  for (size_t u = 0; u < receivers.size(); ++u)
    std::printf(" %s %llu packets,", cfg.lidar.units[u].name.c_str(), static_cast<unsigned long long>(packets[u]));
  std::printf(" INS %llu sentences\n", static_cast<unsigned long long>(sentences.load()));
  if (!pcap_ok || !log_ok || !m) {
    std::fprintf(stderr, "rhpos record: writing the run folder failed (disk full?); the recording is incomplete\n");
    return kExitUserError;
  }
  for (const char* f : {"lidar.pcap", "ins.log", "config.yaml", "manifest.yaml"}) cli::print_wrote((out / f).string());
  return kExitOk;
}

const rhpos::tool::Registration reg("record", spec(), &run);

}  // namespace
