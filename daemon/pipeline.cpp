#include "daemon/pipeline.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <cmath>
#include <thread>

#include "config/localizer_params.hpp"
#include "config/logging.hpp"
#include "daemon/alloc_probe.hpp"
#include "daemon/black_box.hpp"
#include "daemon/spsc_queue.hpp"
#include "drivers/can/pcap_sink.hpp"
#include "drivers/can/publisher.hpp"
#include "fusion/guidance/guide.hpp"
#include "drivers/can/socketcan_sink.hpp"
#include "drivers/ins/serial_reader.hpp"
#include "drivers/ins/sirius_modbus.hpp"
#include "drivers/lidar/decoder.hpp"
#include "drivers/lidar/udp_receiver.hpp"
#include "drivers/modbus/server.hpp"
#include "fusion/localizer/localizer.hpp"
#include "fusion/localizer/publication.hpp"
#include "perception/stage/perception_stage.hpp"
#include "config/clock.hpp"

namespace rhpos::daemon {
namespace {

constexpr int kPollMs = 100;
/// Revolutions waiting per unit: the localizer takes the newest, so more would only be skipped.
constexpr size_t kRevolutionSlots = 4;
/// INS samples waiting: 1.3 s at 200 Hz, far beyond any stall the localizer thread has.
constexpr size_t kInsSlots = 256;
constexpr size_t kCommandSlots = 16;
/// Fixes waiting for the fusion thread: it takes one in microseconds, so a few cover any stall.
constexpr size_t kFixSlots = 8;
/// Room for any fix's points: a 30 cm sphere at 3 m carries well under a thousand returns.
constexpr size_t kFixPointsReserve = 4096;
/// Points a revolution buffer is reserved for: 16 lasers x 2 firings x 12 blocks x ~90 packets, dual.
constexpr size_t kRevolutionPointsReserve = 16 * 2 * 12 * 90 * 2;

/// One revolution and when its last packet arrived (for the latency figure).
struct RevolutionFrame {
  perception::Revolution revolution;
  int64_t last_packet_rx_ns = 0;
};

/// A fix on its way from perception to fusion.
struct FixMessage {
  perception::TargetFix fix;
  double t_trigger_s = 0;        ///< end of the revolution that completed the frame (sensor time)
  int64_t last_packet_rx_ns = 0; ///< when its last packet arrived (the latency's start)
};

struct InsMessage {
  int64_t read_ns = 0;  ///< when the INS thread had it (the stamp can be earlier: wire time)
  bool imu = false;
  fusion::InsSample nav;
  fusion::ImuSample imu_sample;
};

int64_t to_ns(double t_s) { return static_cast<int64_t>(std::llround(t_s * 1e9)); }

/// An eventfd: wakes a thread blocked in poll() (at stop, or when its input has arrived). Signalling
/// is one write(2), no lock; the consumer waits in wait() instead of polling its queues.
class Wakeup {
 public:
  Wakeup() : fd_(eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)) {}
  ~Wakeup() {
    if (fd_ >= 0) close(fd_);
  }
  Wakeup(const Wakeup&) = delete;
  Wakeup& operator=(const Wakeup&) = delete;
  int fd() const { return fd_; }
  void signal() const {
    const uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = write(fd_, &one, sizeof(one));
  }
  /// Waits until signalled or `timeout_ms` passed, and clears the signal.
  void wait(int timeout_ms) const {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) > 0) {
      uint64_t n = 0;
      [[maybe_unused]] const ssize_t r = read(fd_, &n, sizeof(n));
    }
  }

 private:
  int fd_;
};

}  // namespace

struct Pipeline::Impl {
  Impl(const config::Config& c, uint64_t first_sequence)
      : config(c),
        sequence_base(first_sequence),
        perception_params(config::perception_stage_params(c)),
        perception(perception_params),
        localizer(config::localizer_params(c)),
        ins_refusal_limit(c.logging.repeat_interval_s),
        command_limit(c.logging.repeat_interval_s, logging::kPeerLogBurst),
        command_drop_limit(c.logging.repeat_interval_s, logging::kPeerLogBurst) {
    fusion_counters.store(counted);  // "no fix yet" before the fusion thread's first pass
    fix_queue.for_each_slot([](FixMessage& m) {
      m.fix.points_B.reserve(kFixPointsReserve);
      m.fix.point_unit.reserve(kFixPointsReserve);
      m.fix.detail.reserve(256);
    });
    for (size_t i = 0; i < c.lidar.units.size(); ++i) {
      decoders.push_back(std::make_unique<lidar::UnitDecoder>(c.lidar.units[i], static_cast<int>(i),
                                                              c.logging.repeat_interval_s));
      receivers.push_back(std::make_unique<lidar::UdpReceiver>());
      revolutions.push_back(std::make_unique<SpscQueue<RevolutionFrame, kRevolutionSlots>>());
      revolutions.back()->for_each_slot(
          [](RevolutionFrame& f) { f.revolution.points.reserve(kRevolutionPointsReserve); });
    }
  }

  config::Config config;
  uint64_t sequence_base;  ///< the pose sequence (Modbus heartbeat) goes on from here
  std::shared_ptr<spdlog::logger> log = logging::get("pipeline");
  std::atomic<bool> stop{false};
  Wakeup wake;

  // LiDAR thread.
  std::vector<std::unique_ptr<lidar::UnitDecoder>> decoders;
  std::vector<std::unique_ptr<lidar::UdpReceiver>> receivers;
  std::vector<std::unique_ptr<SpscQueue<RevolutionFrame, kRevolutionSlots>>> revolutions;
  std::atomic<uint64_t> revolutions_refused_total{0};
  Heartbeat lidar_beat;

  // INS thread.
  SpscQueue<InsMessage, kInsSlots> ins_queue;
  std::unique_ptr<ins::SerialReader> ins_reader;            ///< ins.transport serial
  std::unique_ptr<ins::SiriusModbusReader> ins_modbus_reader;  ///< ins.transport modbus_tcp
  uint64_t ins_nav_seen = 0;  ///< INS thread only
  std::atomic<uint64_t> ins_samples{0};
  std::atomic<int64_t> last_ins_rx_ns{0};
  Heartbeat ins_beat;

  // Perception thread: revolutions -> fixes, with the prior the fusion thread last published.
  perception::PerceptionStageParams perception_params;
  perception::PerceptionStage perception;
  /// A controller's re-initialisation, as the fusion thread takes it: the generation turns odd, the
  /// moment it is taken (CLOCK_MONOTONIC) is read, the filter restarts and its prior is stored, the
  /// moment is published, and the generation turns even. The perception thread starts its stage
  /// over (tracks and all) before the first revolution received at or after that moment; older
  /// ones still belong to the old stage, as in replay, where the command falls between inputs.
  std::atomic<uint64_t> perception_generation{0};
  std::atomic<int64_t> perception_restart_rx_ns{0};
  Seqlock<perception::MotionPrior> prior;  ///< plain numbers, handed over whole
  SpscQueue<FixMessage, kFixSlots> fix_queue;
  Wakeup perception_wake;  ///< a revolution is queued
  std::atomic<uint64_t> frames{0}, fixes_found{0}, fixes_lost{0};
  /// The rig check's state as the perception thread last left it (plain numbers, for the status).
  struct RigSnapshot {
    uint32_t moved = 0, disagreeing = 0;  ///< by unit bit
    std::array<double, perception::kMaxUnits> disagreement_m{};
    std::array<uint64_t, perception::kMaxUnits> comparisons{};
    uint64_t fixes_units_disagree = 0;
    // Sphere quality: the newest fix's known and free radius, its lines and points per unit.
    bool have_fix = false;
    double radius_m = 0, free_radius_m = 0, free_radius_sigma_m = 0;
    std::array<int, perception::kMaxUnits> rings{}, points{};
    uint64_t frames = 0, fixes = 0;
  };
  Seqlock<RigSnapshot> rig;
  std::atomic<uint32_t> units_moved{0};  ///< bit u: unit u flagged moved
  Heartbeat perception_beat;

  // Fusion thread: INS samples and fixes -> the filter -> the latest pose (the code `rhpos replay` runs).
  fusion::Localizer localizer;
  SpscQueue<modbus::Command, kCommandSlots> commands;
  Wakeup fusion_wake;  ///< an INS sample or a fix is queued
  Seqlock<fusion::FusedPose> latest;
  // Guidance against the design, on every published pose (docs/guidance.md); `rhpos replay` runs
  // the same Guide on the same poses.
  std::optional<fusion::guidance::Guide> guide;
  Seqlock<fusion::guidance::GuidanceOutput> latest_guidance;
  /// The newest boom reading the controller wrote (Modbus 110..112), newest wins: a flood of
  /// readings never crowds the command queue.
  Seqlock<fusion::guidance::TimedBoomReading> latest_boom;
  LatencyHistogram latency;
  /// What the fusion thread counts, as one snapshot: it writes `counted` (its own copy) and
  /// publishes it whole once per pass; the status reads the snapshot, never a half-updated set.
  struct FusionCounters {
    fusion::LocalizerCounters localizer;
    uint64_t fixes = 0, fixes_rejected = 0;  ///< fix records taken: accepted, and every other outcome
    uint64_t poses = 0, poses_aged = 0;      ///< poses taken from the localizer; published not valid for age
    uint64_t fixes_superseded = 0;           ///< fixes of revolutions received before a re-initialisation: dropped
    double last_fix_t_s = -1;                ///< the newest accepted fix's time (-1: none yet)
    int selected_target = 0;                 ///< the controller's choice as acted on (0: automatic)
    uint32_t targets_disturbed = 0;          ///< bit k: survey target k flagged disturbed
    uint64_t acknowledgements = 0;           ///< disturbed targets acknowledged by the controller (Modbus 103)
  };
  FusionCounters counted;  ///< fusion thread only
  fusion::LocalizerCounters ins_logged;  ///< fusion thread only: the INS counters as last logged
  Seqlock<FusionCounters> fusion_counters;
  logging::RateLimit ins_refusal_limit;
  Heartbeat fusion_beat;
  // A controller (or anyone who may write) decides how often these are logged.
  logging::RateLimit command_limit, command_drop_limit;

  // Outputs.
  std::unique_ptr<modbus::Server> modbus_server;
  Heartbeat modbus_beat;
  std::unique_ptr<can::SocketCanSink> can_bus;
  std::unique_ptr<can::PcapSink> can_pcap;
  std::unique_ptr<can::Publisher> can_publisher;
  Heartbeat can_beat;
  uint64_t can_last_cycles = 0;

  // The black box (recording.enabled): fed by the data threads, written by its own thread.
  std::unique_ptr<BlackBox> black_box;
  std::string black_box_error;  ///< why recording.enabled could not be honoured ("" when it is)
  Wakeup recorder_wake;         ///< rung at stop only

  std::vector<std::thread> threads;
  std::vector<NamedHeartbeat> beats;
  std::atomic<int> rt_requested{0}, rt_granted{0};

  void note_realtime(const RealtimeOutcome& o, const std::string& what) {
    log_realtime_outcome(o, what + " thread");
    if (o.requested) {
      rt_requested.fetch_add(1);
      if (o.granted) rt_granted.fetch_add(1);
    }
  }

  void lidar_thread();
  void ins_thread();
  void perception_thread();
  void fusion_thread();
  void recorder_thread();
  /// The localizer's INS refusal counters into the health atomics, and the rate-limited log line.
  void note_ins_refusals();
  void modbus_thread();
  void can_thread();
  bool pose_for_output(fusion::FusedPose& out) const {
    if (latest.version() == 0) return false;
    out = latest.load();
    return true;
  }
  bool guidance_for_output(fusion::guidance::GuidanceOutput& out) const {
    if (latest_guidance.version() == 0) return false;
    out = latest_guidance.load();
    return true;
  }
};

void Pipeline::Impl::lidar_thread() {
  note_realtime(apply_thread_realtime(config.realtime.lidar, "rhpos-lidar"), "lidar");
  std::vector<pollfd> fds;
  for (const auto& r : receivers) fds.push_back({r->fd(), POLLIN, 0});
  fds.push_back({wake.fd(), POLLIN, 0});
  int64_t rx_ns = 0;
  size_t unit = 0;
  uint64_t closed = 0;
  // The decoder hands over a complete revolution; its points buffer is swapped with the slot's,
  // which is as large, so the decoder keeps a reserved buffer and nothing is allocated.
  const lidar::RevolutionSink sink = [&](perception::Revolution& r) {
    const bool ok = revolutions[unit]->try_emplace([&](RevolutionFrame& f) {
      f.revolution.unit = r.unit;
      f.revolution.index = r.index;
      f.revolution.t_start_s = r.t_start_s;
      f.revolution.t_end_s = r.t_end_s;
      std::swap(f.revolution.points, r.points);
      f.last_packet_rx_ns = rx_ns;
    });
    if (!ok) revolutions_refused_total.fetch_add(1, std::memory_order_relaxed);
    perception_wake.signal();
    if (++closed == kWarmupFrames * receivers.size()) alloc_probe::count_this_thread(alloc_probe::kLidar);
  };
  while (!stop.load(std::memory_order_relaxed)) {
    lidar_beat.beat();
    const int n = poll(fds.data(), fds.size(), kPollMs);
    if (n < 0) continue;
    for (unit = 0; unit < receivers.size(); ++unit) {
      if (!(fds[unit].revents & POLLIN)) continue;
      for (int batches = 0; batches < 64; ++batches) {
        const int got = receivers[unit]->receive_batch();
        if (got <= 0) break;
        for (int i = 0; i < got; ++i) {
          rx_ns = to_ns(receivers[unit]->receive_time_s(i));
          if (black_box) black_box->on_datagram(unit, receivers[unit]->receive_time_s(i), receivers[unit]->payload(i));
          decoders[unit]->push(receivers[unit]->payload(i), receivers[unit]->receive_time_s(i), sink);
        }
        if (got < lidar::UdpReceiver::kBatch) break;
      }
    }
    const double now_s = clock::monotonic_s();
    for (auto& d : decoders) d->check_quiet(now_s);
  }
  alloc_probe::count_this_thread(alloc_probe::kNone);
}

void Pipeline::Impl::perception_thread() {
  note_realtime(apply_thread_realtime(config.realtime.perception, "rhpos-percept"), "perception");
  // The newest revolution of each unit, oldest first, so a frame meets its units in arrival order.
  // On overload the queue drops the oldest revolution (counted): perception never falls behind.
  std::vector<RevolutionFrame> current(revolutions.size());
  RigSnapshot snap;  // the rig and the sphere as the status shows them
  std::vector<bool> held(revolutions.size(), false);
  for (auto& f : current) f.revolution.points.reserve(kRevolutionPointsReserve);
  uint64_t processed = 0;
  uint64_t generation = 0;
  bool restart_pending = false;
  int64_t restart_rx_ns = 0;
  while (!stop.load(std::memory_order_relaxed)) {
    perception_beat.beat();
    for (size_t u = 0; u < revolutions.size(); ++u) {
      uint64_t skipped = 0;
      if (!held[u] && revolutions[u]->pop_newest_swap(current[u], skipped)) held[u] = true;
    }
    size_t next = revolutions.size();
    for (size_t u = 0; u < revolutions.size(); ++u)
      if (held[u] && (next == revolutions.size() || current[u].last_packet_rx_ns < current[next].last_packet_rx_ns))
        next = u;
    if (next == revolutions.size()) {
      perception_wake.wait(kPollMs);
      continue;
    }
    // Read after the revolution was taken: a re-initialisation not seen yet is taken later than this
    // revolution arrived, so the revolution belongs to the old stage. One being taken right now
    // (odd) is waited for: its moment decides.
    uint64_t g = perception_generation.load(std::memory_order_acquire);
    while ((g & 1) && !stop.load(std::memory_order_relaxed)) {
      perception_wake.wait(1);
      g = perception_generation.load(std::memory_order_acquire);
    }
    if (g != generation) {
      generation = g;
      restart_pending = true;
      restart_rx_ns = perception_restart_rx_ns.load(std::memory_order_relaxed);
    }
    held[next] = false;
    // The stage starts over with the first revolution received after the re-initialisation.
    if (restart_pending && current[next].last_packet_rx_ns >= restart_rx_ns) {
      restart_pending = false;
      perception.restart();
    }
    const perception::MotionPrior motion = prior.load();
    const uint64_t frames_before = perception.counters().frames;
    const perception::TargetFix* fix = perception.on_revolution(current[next].revolution, motion);
    frames.fetch_add(1, std::memory_order_relaxed);
    if (perception.counters().frames != frames_before) {
      const auto& status = perception.unit_agreement().status();
      snap.moved = snap.disagreeing = 0;
      for (size_t u = 0; u < status.size() && u < perception::kMaxUnits; ++u) {
        snap.moved |= status[u].moved ? 1u << u : 0u;
        snap.disagreeing |= status[u].disagreeing ? 1u << u : 0u;
        snap.disagreement_m[u] = status[u].disagreement_m;
        snap.comparisons[u] = status[u].comparisons;
      }
      snap.fixes_units_disagree = perception.counters().fixes_units_disagree;
      snap.frames = perception.counters().frames;
      snap.fixes = perception.counters().fixes_found;
      if (fix) {
        snap.have_fix = true;
        snap.radius_m = fix->radius_m;
        snap.free_radius_m = fix->free_radius_m;
        snap.free_radius_sigma_m = fix->free_radius_sigma_m;
        snap.rings.fill(0);
        snap.points.fill(0);
        const std::vector<int>& scan_units = perception.scan_units();
        for (size_t k = 0; k < scan_units.size() && k < static_cast<size_t>(fix->unit_count); ++k) {
          const size_t u = static_cast<size_t>(scan_units[k]);
          if (u >= perception::kMaxUnits) continue;
          snap.rings[u] = fix->units[k].rings;
          snap.points[u] = fix->units[k].points;
        }
      }
      rig.store(snap);
      units_moved.store(snap.moved, std::memory_order_relaxed);
    }
    if (fix) {
      fixes_found.fetch_add(1, std::memory_order_relaxed);
      const double t_trigger = perception.last_trigger_s();
      const int64_t rx_ns = current[next].last_packet_rx_ns;
      // Copy-assigned into the slot's reserved buffers: no allocation.
      if (fix_queue.try_emplace([&](FixMessage& m) {
            m.fix = *fix;
            m.t_trigger_s = t_trigger;
            m.last_packet_rx_ns = rx_ns;
          }))
        fusion_wake.signal();
      else
        fixes_lost.fetch_add(1, std::memory_order_relaxed);
    }
    if (++processed == kWarmupFrames) alloc_probe::count_this_thread(alloc_probe::kPerception);
  }
  alloc_probe::count_this_thread(alloc_probe::kNone);
}

void Pipeline::Impl::note_ins_refusals() {
  const fusion::LocalizerCounters c = localizer.counters();
  const fusion::LocalizerCounters& was = ins_logged;
  uint64_t total = 0, before = 0;
  for (size_t i = 0; i < fusion::kInsRefusalCount; ++i) {
    total += c.ins_refused[i];
    before += was.ins_refused[i];
  }
  if (c.ins_restarts != was.ins_restarts)
    log->warn("INS: after a silence its samples started a new track ({} so far), taken up as an INS jump; valid "
              "again after the next fix",
              c.ins_restarts);
  if (c.ins_steps_accepted != was.ins_steps_accepted)
    log->warn("INS: a persistent step confirmed by the LiDAR fixes was taken up ({} so far); valid again after the "
              "next fix",
              c.ins_steps_accepted);
  ins_logged = c;
  // Only a refusal logs (the error path may allocate; the data path does not).
  if (total == before) return;
  uint64_t held = 0;
  if (ins_refusal_limit.allow(held))
    log->warn("{} ({} more refused since the last message, {} in all)", fusion::describe(localizer.last_ins_refusal()),
              held, total);
}

void Pipeline::Impl::fusion_thread() {
  note_realtime(apply_thread_realtime(config.realtime.fusion, "rhpos-fusion"), "fusion");
  std::vector<fusion::FusedPose> poses_out;
  std::vector<fusion::FixRecord> fixes_out;
  std::vector<fusion::InsRecord> ins_out;
  poses_out.reserve(1024);  // as the localizer's own buffers: a burst never makes them grow
  fixes_out.reserve(64);
  ins_out.reserve(1024);
  modbus::Command command;
  uint64_t warm = 0;
  int64_t reinitialised_rx_ns = INT64_MIN;  // the last re-initialisation the controller asked for
  // When and what goes out: fusion/localizer/publication.hpp (the policy `rhpos replay` runs too).
  fusion::Publication publication(config::publication_params(config), sequence_base);
  // Two senders on a unit's port: its fixes cannot be trusted, whatever the filter thinks of them.
  auto lidar_in_dispute = [&](int64_t now_ns) {
    const double now_s = static_cast<double>(now_ns) * 1e-9;
    for (const auto& d : decoders)
      if (d->sender_conflict(now_s)) return true;
    return false;
  };
  fusion::guidance::BoomTrack boom;
  uint64_t boom_version = 0;
  auto publish = [&](int64_t now_ns) {
    latest.store(publication.published());
    if (guide) {
      // A reading is taken once however often the pose goes out; one missed between two publishes
      // only makes the rate span two intervals.
      // The version is a hint; the reading's own time says whether it is new (a write between the
      // two reads would otherwise be taken twice, as its own predecessor).
      if (const uint64_t v = latest_boom.version(); v != boom_version) {
        boom_version = v;
        const fusion::guidance::TimedBoomReading r = latest_boom.load();
        if (boom.count == 0 || r.t_s != boom.newest.t_s) {
          boom.take(r);
          if (black_box) black_box->on_boom(r);
        }
      }
      latest_guidance.store(guide->evaluate(publication.published(), &boom, static_cast<double>(now_ns) * 1e-9));
    }
    counted.poses_aged = publication.aged();
    if (black_box) black_box->on_output(static_cast<double>(now_ns) * 1e-9, publication.published());
  };
  while (!stop.load(std::memory_order_relaxed)) {
    fusion_beat.beat();
    bool worked = false;
    // The rig check (a unit flagged moved) goes out with the next pose, as replay has it.
    localizer.set_units_moved(units_moved.load(std::memory_order_relaxed));
    // Samples first: a fix describes a time half a revolution before its last packet, which the
    // samples already here cover; the filter applies it at its own time either way.
    while (const InsMessage* msg = ins_queue.peek()) {
      if (msg->imu) {
        localizer.on_imu(msg->imu_sample);
      } else {
        localizer.on_ins(msg->nav);
        note_ins_refusals();
      }
      ins_queue.pop();
      worked = true;
    }
    if (worked) prior.store(localizer.prior());
    while (const FixMessage* m = fix_queue.peek()) {
      const int64_t rx_ns = m->last_packet_rx_ns;
      if (rx_ns < reinitialised_rx_ns) {
        // Its revolution came before the controller's re-initialisation: replay gives it to the old
        // filter, which the re-initialisation then forgets.
        fix_queue.pop();
        ++counted.fixes_superseded;
        worked = true;
        continue;
      }
      localizer.on_fix(m->fix, m->t_trigger_s);
      fix_queue.pop();
      worked = true;
      // The fix goes out now, on the newest sample, not at the next one (while the INS talks).
      const int64_t now_ns = clock::monotonic_ns();
      if (publication.wants_fix_pose(now_ns))
        if (const std::optional<fusion::FusedPose> p = localizer.pose_now()) {
          publication.on_fix_pose(*p, now_ns, lidar_in_dispute(now_ns));
          publish(now_ns);
          latency.record(clock::monotonic_ns() - rx_ns);
        }
      prior.store(localizer.prior());
    }
    while (commands.try_pop(command)) {
      worked = true;
      const bool reinitialise = command.kind == modbus::Command::Kind::kReinitialise;
      if (reinitialise) perception_generation.fetch_add(1, std::memory_order_acq_rel);  // odd: being taken
      const int64_t taken_ns = clock::monotonic_ns();
      // Recorded as taken, before it acts: replay applies it at the same point (commands.csv).
      if (black_box) {
        const bool select = command.kind == modbus::Command::Kind::kSelectTarget;
        black_box->on_command(static_cast<double>(taken_ns) * 1e-9,
                              select ? "select_target" : reinitialise ? "reinitialise" : "acknowledge_targets",
                              select ? command.target_id : 1);
      }
      if (command.kind == modbus::Command::Kind::kSelectTarget) {
        // Validated against the survey by the register map; checked again here, where it acts.
        if (localizer.select_target(command.target_id)) {
          counted.selected_target = command.target_id;
          if (command.target_id == 0)
            logging::limited(*log, spdlog::level::info, command_limit, "Modbus commands taken",
                             "Modbus: the controller returned the target choice to automatic");
          else
            logging::limited(*log, spdlog::level::info, command_limit, "Modbus commands taken",
                             "Modbus: target {} selected by the controller; fixes of other targets are refused",
                             command.target_id);
        } else {
          logging::limited(*log, spdlog::level::warn, command_limit, "Modbus commands taken",
                           "Modbus: target {} selected by the controller is not in survey.targets; the choice "
                           "stays as it was",
                           command.target_id);
        }
      } else if (command.kind == modbus::Command::Kind::kAcknowledgeTargets) {
        const uint32_t was = localizer.targets_disturbed();
        localizer.acknowledge_targets();
        ++counted.acknowledgements;
        logging::limited(*log, spdlog::level::warn, command_limit, "Modbus commands taken",
                         "Modbus: the controller acknowledged the disturbed target(s) (mask {:#x}); the watch starts "
                         "again and the pose is valid with the next agreeing fixes",
                         was);
      } else if (reinitialise) {
        localizer.reinitialise();
        reinitialised_rx_ns = taken_ns;
        prior.store(localizer.prior());  // the survey's prediction, as replay's stage reads it
        perception_restart_rx_ns.store(taken_ns, std::memory_order_relaxed);
        perception_generation.fetch_add(1, std::memory_order_release);  // even: taken at taken_ns
        perception_wake.signal();
        logging::limited(*log, spdlog::level::warn, command_limit, "Modbus commands taken",
                         "Modbus: the controller re-initialised the filter; initialising until the next fix");
      }
    }
    poses_out.clear();
    fixes_out.clear();
    ins_out.clear();
    localizer.take_poses(poses_out);
    localizer.take_fixes(fixes_out);
    localizer.take_ins(ins_out);
    for (const auto& f : fixes_out) {
      if (f.outcome == fusion::FixOutcome::kAccepted) {
        ++counted.fixes;
        counted.last_fix_t_s = f.t_s;
      } else {
        ++counted.fixes_rejected;
      }
    }
    if (const uint32_t disturbed = localizer.targets_disturbed(); disturbed != counted.targets_disturbed) {
      const uint32_t raised = disturbed & ~counted.targets_disturbed;
      for (size_t k = 0; k < config.survey.targets.size() && k < 32; ++k)
        if (raised & (1u << k))
          log->error("target {} DISTURBED: its fixes moved {:.1f} cm while the INS says the machine stood; the pose "
                     "is not valid until the controller acknowledges (Modbus register 103) or a re-survey is loaded",
                     config.survey.targets[k].id, 100 * localizer.target_watch().last_shift_m());
      counted.targets_disturbed = disturbed;
      worked = true;
    }
    const int64_t now_ns = clock::monotonic_ns();
    if (!poses_out.empty()) {
      publication.on_new_pose(poses_out.back(), now_ns, lidar_in_dispute(now_ns));
      publish(now_ns);
      counted.poses += poses_out.size();
      if (++warm == kWarmupFrames * 20) alloc_probe::count_this_thread(alloc_probe::kFusion);
    } else if (publication.on_idle(now_ns)) {
      publish(now_ns);
    }
    if (worked) {
      counted.localizer = localizer.counters();
      fusion_counters.store(counted);
    }
    // Nothing queued: sleep until a producer rings, or one INS period (the stale-pose clock).
    if (!worked)
      fusion_wake.wait(publication.any() ? std::max(1, static_cast<int>(publication.stale_period_ns() / 1000000))
                                         : kPollMs);
  }
  alloc_probe::count_this_thread(alloc_probe::kNone);
}

void Pipeline::Impl::recorder_thread() {
  // Wakes on a timer, not on each input: the disk is written in batches, and the data threads never
  // ring for it. The queues hold well over a second of every input.
  constexpr int kRecorderPeriodMs = 50;
  while (!stop.load(std::memory_order_relaxed)) {
    black_box->drain(clock::monotonic_s());
    recorder_wake.wait(kRecorderPeriodMs);
  }
  black_box->close(clock::monotonic_s());
}

void Pipeline::Impl::ins_thread() {
  note_realtime(apply_thread_realtime(config.realtime.ins, "rhpos-ins"), "ins");
  if (ins_modbus_reader)
    ins_modbus_reader->run(stop);
  else
    ins_reader->run(stop);
  alloc_probe::count_this_thread(alloc_probe::kNone);
}

void Pipeline::Impl::can_thread() {
  note_realtime(apply_thread_realtime(config.realtime.can, "rhpos-can"), "can");
  can_publisher->run();
}

void Pipeline::Impl::modbus_thread() {
  note_realtime(apply_thread_realtime(config.realtime.modbus, "rhpos-modbus"), "modbus");
  // Its heartbeat is the server loop's own turn (TurnHook): a liveness check that needs no
  // connection slot, so clients holding every slot cannot stop the watchdog.
  modbus_server->run();
}

Pipeline::Pipeline(const config::Config& config, uint64_t first_sequence)
    : impl_(std::make_unique<Impl>(config, first_sequence)) {}

Pipeline::~Pipeline() { stop(); }

bool Pipeline::start(std::string& error) {
  auto& m = *impl_;
  error.clear();
  if (m.config.recording.enabled) {
    // Positioning does not depend on the black box: one that cannot record is reported, not fatal.
    m.black_box = std::make_unique<BlackBox>(m.config, logging::get("blackbox"));
    if (!m.black_box->open(m.black_box_error)) {
      m.log->error("black box: {}; rhposd runs without recording", m.black_box_error);
      m.black_box.reset();
    }
  }
  if (m.config.design.enabled || m.config.boom.enabled) {
    std::string e;
    m.guide = fusion::guidance::Guide::build(m.config.design, m.config.boom, fusion::vec3(m.config.body.reference_point_m),
                                             m.config.fusion.fix_attitude_sigma_deg, e);
    if (!m.guide) error += (error.empty() ? "" : "; ") + std::string("guidance: ") + e;
  }
  for (size_t i = 0; i < m.receivers.size(); ++i) {
    const auto& u = m.config.lidar.units[i];
    std::string e;
    if (!m.receivers[i]->open(u.bind_address, u.port, m.config.lidar.receive_buffer_bytes, e) ||
        !m.receivers[i]->set_source(u.name, u.source_address, u.source_port, e))
      error += (error.empty() ? "" : "; ") + std::string("LiDAR unit ") + u.name + ": " + e;
  }
  {
    ins::SerialReader::Handlers handlers;
    uint64_t* nav_count = &m.ins_nav_seen;
    handlers.on_nav = [&m, nav_count](const fusion::InsSample& s) {
      InsMessage msg;
      msg.read_ns = clock::monotonic_ns();
      msg.nav = s;
      m.ins_queue.try_push(msg);
      m.fusion_wake.signal();
      m.ins_samples.fetch_add(1, std::memory_order_relaxed);
      m.last_ins_rx_ns.store(to_ns(s.t_s), std::memory_order_relaxed);
      // Counted from 3 s on: the reader's per-read line buffer has grown to the usual burst by then.
      if (++*nav_count == 300) alloc_probe::count_this_thread(alloc_probe::kIns);
    };
    handlers.on_imu = [&m](const fusion::ImuSample& s) {
      InsMessage msg;
      msg.read_ns = clock::monotonic_ns();
      msg.imu = true;
      msg.imu_sample = s;
      m.ins_queue.try_push(msg);
      m.fusion_wake.signal();
    };
    handlers.on_turn = [&m] { m.ins_beat.beat(); };
    if (m.black_box)
      handlers.on_sentence = [&m](const ins::Decoded& d, std::string_view line) { m.black_box->on_sentence(d.t_s, line); };
    if (m.config.ins.transport == config::InsTransport::kModbusTcp) {
      ins::SiriusModbusReader::Handlers mh;
      mh.on_nav = handlers.on_nav;
      mh.on_imu = handlers.on_imu;
      mh.on_turn = handlers.on_turn;
      m.ins_modbus_reader = std::make_unique<ins::SiriusModbusReader>(
          ins::SiriusModbusOptions::from_config(m.config.ins.modbus_tcp),
          ins::AttitudeSigns{m.config.ins.flip_pitch, m.config.ins.flip_roll}, m.config.ins.expected_rate_hz,
          std::move(mh), m.config.logging.repeat_interval_s);
    } else {
      m.ins_reader = std::make_unique<ins::SerialReader>(
          ins::SerialReaderOptions::from_config(m.config.ins, m.config.logging.repeat_interval_s),
          ins::DecoderOptions::from_config(m.config.ins), std::move(handlers));
      if (!m.ins_reader->configuration_error().empty())
        error += (error.empty() ? "" : "; ") + std::string("INS: ") + m.ins_reader->configuration_error();
    }
  }
  if (m.config.outputs.can.enabled) {
    std::vector<can::FrameSink*> sinks;
    std::string e;
    if (!m.config.outputs.can.interface.empty()) {
      m.can_bus = std::make_unique<can::SocketCanSink>(m.config.outputs.can.interface, m.config.outputs.can.fd);
      // A bus that is not there yet is no reason not to start: the sink reopens with backoff.
      if (!m.can_bus->open(e)) m.log->warn("CAN: {} (retrying in the background)", e);
      sinks.push_back(m.can_bus.get());
    }
    if (!m.config.outputs.can.pcap_path.empty()) {
      m.can_pcap = std::make_unique<can::PcapSink>();
      if (!m.can_pcap->open(m.config.outputs.can.pcap_path, e))
        error += (error.empty() ? "" : "; ") + std::string("CAN pcap: ") + e;
      sinks.push_back(m.can_pcap.get());
    }
    m.can_publisher = std::make_unique<can::Publisher>(
        m.config.outputs.can, [&m](fusion::FusedPose& out) { return m.pose_for_output(out); }, sinks);
    if (m.guide)
      m.can_publisher->set_guidance([&m](fusion::guidance::GuidanceOutput& out) { return m.guidance_for_output(out); });
  }
  if (m.config.outputs.modbus.enabled) {
    std::vector<int> ids;
    for (const auto& t : m.config.survey.targets) ids.push_back(t.id);
    m.modbus_server = std::make_unique<modbus::Server>(
        m.config.outputs.modbus, ids,
        [&m](fusion::FusedPose& out) { return m.pose_for_output(out); },
        [&m](const modbus::Command& c) {
          if (c.kind == modbus::Command::Kind::kBoom || c.kind == modbus::Command::Kind::kBoomOutOfRange) {
            m.latest_boom.store({c.boom, clock::monotonic_s(), c.kind == modbus::Command::Kind::kBoomOutOfRange});
            return;
          }
          if (!m.commands.try_push(c))
            logging::limited(*m.log, spdlog::level::warn, m.command_drop_limit, "Modbus commands dropped",
                             "Modbus command dropped: the localizer is not taking them");
        },
        [&m] { m.modbus_beat.beat(); }, m.config.logging.repeat_interval_s);
    m.modbus_server->set_guidance([&m](fusion::guidance::GuidanceOutput& out) { return m.guidance_for_output(out); },
                                  m.config.boom);
    std::string e;
    if (!m.modbus_server->open(e)) error += (error.empty() ? "" : "; ") + std::string("Modbus: ") + e;
  }
  if (!error.empty()) {
    for (auto& r : m.receivers) r->close();
    m.modbus_server.reset();
    m.can_publisher.reset();
    m.can_bus.reset();
    m.can_pcap.reset();
    m.ins_reader.reset();
    m.ins_modbus_reader.reset();
    return false;
  }
  m.beats = {{"lidar", &m.lidar_beat},
             {"ins", &m.ins_beat},
             {"perception", &m.perception_beat},
             {"fusion", &m.fusion_beat}};
  if (m.modbus_server) m.beats.push_back({"modbus", &m.modbus_beat});
  if (m.can_publisher) m.beats.push_back({"can", &m.can_beat});
  // Started counts as a beat: before this the watchdog check saw "never" for the threads that beat
  // only once running (and CAN's only after the first probe, a second later) and withheld the
  // watchdog at every start. A thread that never turns is still stale kHeartbeatMaxAgeS later.
  const int64_t started_ns = clock::monotonic_ns();
  for (Heartbeat* b : {&m.lidar_beat, &m.ins_beat, &m.perception_beat, &m.fusion_beat, &m.modbus_beat, &m.can_beat})
    b->beat(started_ns);
  m.threads.emplace_back([&m] { m.lidar_thread(); });
  m.threads.emplace_back([&m] { m.ins_thread(); });
  m.threads.emplace_back([&m] { m.perception_thread(); });
  m.threads.emplace_back([&m] { m.fusion_thread(); });
  if (m.modbus_server) m.threads.emplace_back([&m] { m.modbus_thread(); });
  if (m.can_publisher) m.threads.emplace_back([&m] { m.can_thread(); });
  // Not in the watchdog's beats: a slow disk must never get the positioning restarted.
  if (m.black_box) m.threads.emplace_back([&m] { m.recorder_thread(); });
  running_ = true;
  return true;
}

void Pipeline::stop() {
  if (!running_) return;
  auto& m = *impl_;
  m.stop.store(true);
  m.wake.signal();
  m.perception_wake.signal();
  m.fusion_wake.signal();
  m.recorder_wake.signal();
  if (m.modbus_server) m.modbus_server->stop();
  if (m.can_publisher) m.can_publisher->stop();
  for (auto& t : m.threads) t.join();
  m.threads.clear();
  for (auto& r : m.receivers) r->close();
  m.modbus_server.reset();
  m.can_publisher.reset();
  if (m.can_pcap) m.can_pcap->close();
  running_ = false;
}

Health Pipeline::health() const {
  const auto& m = *impl_;
  Health h;
  for (size_t i = 0; i < m.decoders.size(); ++i) {
    const auto c = m.decoders[i]->counters();
    UnitHealth u;
    u.name = m.decoders[i]->name();
    u.packets = c[lidar::Counter::kPackets];
    const lidar::ReceiveCounters rc = m.receivers[i]->counters();
    u.errors = c.bad_packets() + c[lidar::Counter::kAzimuthJumps] + c[lidar::Counter::kOutOfOrder] +
               c[lidar::Counter::kRepeated] + c[lidar::Counter::kTimeResets] + rc.kernel_drops + rc.truncated;
    u.foreign_packets = rc.foreign;
    if (rc.foreign) u.last_foreign_sender = lidar::format_ipv4(rc.last_foreign_address, rc.last_foreign_port);
    u.sender_conflicts = c[lidar::Counter::kSenderConflicts];
    u.sender_conflict = m.decoders[i]->sender_conflict(clock::monotonic_s());
    u.profile_mismatch = m.decoders[i]->profile_check().mismatch();
    u.revolutions = c[lidar::Counter::kRevolutions];
    u.revolutions_dropped = m.revolutions[i]->dropped_oldest() + m.revolutions[i]->refused();
    u.quiet = m.decoders[i]->quiet();
    if (i < perception::kMaxUnits) {
      const Impl::RigSnapshot r = m.rig.load();
      u.moved = (r.moved >> i) & 1u;
      u.disagreeing = (r.disagreeing >> i) & 1u;
      u.disagreement_m = r.comparisons[i] ? r.disagreement_m[i] : -1;
      u.comparisons = r.comparisons[i];
      u.fix_rings = r.have_fix ? r.rings[i] : -1;
      u.fix_points = r.have_fix ? r.points[i] : -1;
    }
    h.units.push_back(u);
  }
  {
    const Impl::RigSnapshot r = m.rig.load();
    h.fixes_units_disagree = r.fixes_units_disagree;
    h.sphere.frames = r.frames;
    h.sphere.fixes = r.fixes;
    h.sphere.have_fix = r.have_fix;
    h.sphere.radius_m = r.radius_m;
    h.sphere.free_radius_m = r.free_radius_m;
    h.sphere.free_radius_sigma_m = r.free_radius_sigma_m;
  }
  h.ins_samples = m.ins_samples.load();
  if (m.ins_reader) {
    const auto c = m.ins_reader->counters();
    h.ins_errors = c.sentences.total.bad_checksum + c.sentences.total.malformed + c.device_lost + c.open_failures;
  }
  if (m.ins_modbus_reader) {
    const auto c = m.ins_modbus_reader->counters();
    h.ins_errors = c.failures + c.bad_values;
  }
  const int64_t last_ins = m.last_ins_rx_ns.load();
  h.ins_lost = last_ins == 0 || static_cast<double>(clock::monotonic_ns() - last_ins) * 1e-9 > m.config.ins.timeout_s;
  h.ins_dropped = m.ins_queue.refused();
  const Impl::FusionCounters f = m.fusion_counters.load();
  h.fixes = f.fixes;
  h.fixes_dropped = m.fixes_lost.load();
  h.fixes_rejected = f.fixes_rejected;
  h.fixes_rejected_motion = f.localizer.fixes_rejected_motion;
  h.fixes_rejected_uninformative = f.localizer.fixes_rejected_uninformative;
  h.ins_refused = f.localizer.ins_refused;
  h.ins_steps_accepted = f.localizer.ins_steps_accepted;
  h.ins_out_of_order = f.localizer.ins_out_of_order;
  h.ins_restarts = f.localizer.ins_restarts;
  h.ins_clock_resets = f.localizer.ins_clock_resets + f.localizer.imu_clock_resets;
  h.ins_time_outliers = f.localizer.ins_time_outliers;
  h.selected_target = f.selected_target;
  h.reinitialisations = f.localizer.reinitialisations;
  h.targets_flagged_disturbed = f.localizer.targets_flagged_disturbed;
  h.target_pairs = f.localizer.target_pairs;
  h.target_pairs_accepted = f.localizer.target_pairs_accepted;
  h.target_pairs_rejected = f.localizer.target_pairs_rejected;
  h.target_acknowledgements = f.acknowledgements;
  for (size_t k = 0; k < m.config.survey.targets.size() && k < 32; ++k)
    if (f.targets_disturbed & (1u << k)) h.targets_disturbed.push_back(m.config.survey.targets[k].id);
  h.fixes_superseded = f.fixes_superseded;
  h.poses = f.poses;
  h.poses_aged = f.poses_aged;
  h.pose = m.latest.load();
  if (m.black_box) h.recording = m.black_box->counters();
  h.recording.enabled = m.config.recording.enabled;
  if (!m.black_box_error.empty()) h.recording.error = m.black_box_error;
  const double last_fix = f.last_fix_t_s;
  h.last_fix_age_s = last_fix < 0 ? -1 : std::max(0.0, static_cast<double>(clock::monotonic_ns()) * 1e-9 - last_fix);
  if (m.modbus_server) {
    const auto c = m.modbus_server->counters();
    h.modbus_enabled = true;
    h.modbus_requests = c.requests;
    h.modbus_clients = static_cast<int>(c.clients_now);
    h.modbus_errors = c.exceptions + c.malformed + c.timeouts + c.send_failures;
    h.modbus_refused = c.clients_rejected;
    h.modbus_evicted = c.clients_evicted;
  }
  if (m.can_publisher) {
    const auto st = m.can_publisher->status();
    h.can_enabled = true;
    h.can_frames = st.frames_sent;
    h.can_errors = st.frames_failed;
  }
  return h;
}

std::vector<NamedHeartbeat> Pipeline::heartbeats() const { return impl_->beats; }

void Pipeline::probe_outputs() {
  auto& m = *impl_;
  if (m.can_publisher) {
    // The publisher counts a cycle every period, with or without a pose: progress means it turns.
    const auto st = m.can_publisher->status();
    const uint64_t cycles = st.cycles + st.cycles_without_pose;
    if (cycles != m.can_last_cycles) m.can_beat.beat();
    m.can_last_cycles = cycles;
  }
}

uint64_t Pipeline::last_sequence() const { return impl_->latest.version() == 0 ? impl_->sequence_base : impl_->latest.load().sequence; }

std::string Pipeline::realtime_summary() const {
  const int req = impl_->rt_requested.load(), got = impl_->rt_granted.load();
  if (req == 0) return "off";
  if (got == req) return "granted";
  return got == 0 ? "not granted" : "partial";
}

const Seqlock<fusion::FusedPose>& Pipeline::latest_pose() const { return impl_->latest; }
const LatencyHistogram& Pipeline::latency() const { return impl_->latency; }
void Pipeline::reset_latency() { impl_->latency.reset(); }
uint64_t Pipeline::data_path_frames() const { return impl_->frames.load(); }

}  // namespace rhpos::daemon
