// The rhpos CAN publisher on a real SocketCAN interface, run inside the QEMU guest of vcan_qemu.sh.
//
// usage: can_vcan_publisher IFACE CYCLES EXPECTED_LOG [--bounce | --fd | --bus-off]
// Publishes CYCLES cycles of known poses through SocketCanSink and writes every frame the socket
// accepted to EXPECTED_LOG in candump -L form ("IFACE 300#40E2...") for the script to compare with
// what candump saw. With --bounce it takes the interface down half way (`ip link set IFACE down`),
// checks that the sink counts it and closes, brings it up and checks that the sink reopens. With --fd
// it sends CAN FD frames (bit-rate switch), logged as candump writes them ("300##5...": flags BRS and FDF).
// With --bus-off it keeps sending (up to 5 s) until a bus-off error frame arrives (the script injects
// one with cansend), then checks that the sink counted it, closed, and reopened for the rest.
// Exit status 0 when the sink's own counters agree with what was expected.

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "drivers/can/frame_codec.hpp"
#include "drivers/can/publisher.hpp"
#include "drivers/can/socketcan_sink.hpp"

namespace {

using namespace rhpos;

/// Records the frames the inner sink accepted.
struct Recorder : can::FrameSink {
  can::FrameSink& inner;
  std::FILE* log;
  std::string iface;
  uint64_t accepted = 0;
  Recorder(can::FrameSink& s, std::FILE* f, std::string i) : inner(s), log(f), iface(std::move(i)) {}
  bool send(const can::Frame& f, int64_t t) override {
    if (!inner.send(f, t)) return false;
    std::fprintf(log, f.fd ? "%s %03X##5" : "%s %03X#", iface.c_str(), f.id);
    for (int i = 0; i < f.len; ++i) std::fprintf(log, "%02X", f.data[static_cast<size_t>(i)]);
    std::fprintf(log, "\n");
    ++accepted;
    return true;
  }
  std::string describe() const override { return inner.describe(); }
};

fusion::FusedPose pose_for(int k) {
  fusion::FusedPose p;
  p.x_m = 1.234 + 0.01 * k;
  p.y_m = -250.5 + 0.2 * k;
  p.z_m = -0.9;
  p.yaw_deg = -90 + k;
  p.pitch_deg = 0.5;
  p.roll_deg = -0.25;
  p.vy_mps = 0.02;
  p.std_x_m = p.std_y_m = p.std_z_m = 0.015;
  p.status = fusion::kStatusFusedValid | fusion::kStatusLidarFixFresh | fusion::kStatusInsOk;
  p.target_id = 1;
  p.fix_age_s = 0.05;
  p.sequence = static_cast<uint64_t>(k);
  return p;
}

int fail(const std::string& what) {
  std::fprintf(stderr, "can_vcan_publisher: %s\n", what.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: can_vcan_publisher IFACE CYCLES EXPECTED_LOG [--bounce | --fd | --bus-off]\n");
    return 2;
  }
  const std::string iface = argv[1];
  const int cycles = std::atoi(argv[2]);
  const bool bounce = argc > 4 && std::string(argv[4]) == "--bounce";
  const bool fd = argc > 4 && std::string(argv[4]) == "--fd";
  const bool bus_off = argc > 4 && std::string(argv[4]) == "--bus-off";
  std::FILE* log = std::fopen(argv[3], "w");
  if (!log) return fail(std::string("cannot write ") + argv[3]);

  can::SocketCanSink sink(iface, fd);
  std::string error;
  if (!sink.open(error)) return fail(error);
  Recorder recorder(sink, log, iface);
  config::Can cfg;
  cfg.interface = iface;
  cfg.fd = fd;
  can::Publisher pub(cfg, nullptr, {&recorder});

  int refused_cycles = 0;
  if (bus_off) {
    // Frames refused around the bus-off are dropped by the sink; the recorder logs only what went out.
    for (int k = 0; k < 500 && sink.status().bus_off == 0; ++k) {
      pub.publish(pose_for(k), 0);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (sink.status().bus_off != 1 || sink.status().open) return fail("no bus-off seen: " + sink.describe());
    std::this_thread::sleep_for(std::chrono::milliseconds(250));  // past the first backoff
    for (int k = 0; k < cycles; ++k) pub.publish(pose_for(k), 0);
    std::fclose(log);
    std::printf("can_vcan_publisher: %s\n", sink.describe().c_str());
    if (sink.status().opens != 2 || sink.status().frames_sent != recorder.accepted)
      return fail("expected one reopen after the bus-off: " + sink.describe());
    return 0;
  }
  for (int k = 0; k < cycles; ++k) {
    if (bounce && k == cycles / 2) {
      if (std::system(("ip link set dev " + iface + " down").c_str()) != 0) return fail("ip link set down failed");
      // Sent while down: refused, counted as interface down, socket closed.
      if (pub.publish(pose_for(k), 0) != 0) return fail("a frame went out on a down interface");
      ++refused_cycles;
      if (sink.status().open || sink.status().interface_down == 0) return fail("down interface not detected: " + sink.describe());
      if (std::system(("ip link set dev " + iface + " up").c_str()) != 0) return fail("ip link set up failed");
      std::this_thread::sleep_for(std::chrono::milliseconds(250));  // past the first backoff (0.1 s)
      continue;
    }
    pub.publish(pose_for(k), 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  std::fclose(log);
  const auto s = sink.status();
  std::printf("can_vcan_publisher: %s\n", sink.describe().c_str());
  const uint64_t expected = static_cast<uint64_t>(cycles - refused_cycles) * can::kFrameCount;
  if (s.frames_sent != expected || recorder.accepted != expected)
    return fail("sent " + std::to_string(s.frames_sent) + " frames, expected " + std::to_string(expected));
  if (bounce && (s.opens != 2 || s.interface_down == 0))
    return fail("expected one reopen after the interface came back: " + sink.describe());
  return 0;
}
