#include "drivers/can/publisher.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "config/logging.hpp"
#include "drivers/can/frame_codec.hpp"
#include "config/clock.hpp"

namespace rhpos::can {
namespace {

}  // namespace

Publisher::Publisher(const config::Can& cfg, PoseSource pose, std::vector<FrameSink*> sinks)
    : cfg_(cfg), pose_source_(std::move(pose)), sinks_(std::move(sinks)) {
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
}

Publisher::~Publisher() {
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

void Publisher::set_guidance(GuidanceSource source) { guidance_source_ = std::move(source); }

int Publisher::send_all(const Frame* frames, size_t count, int64_t t_unix_ns) {
  int sent = 0;
  for (size_t i = 0; i < count; ++i) {
    bool all = true;
    for (auto* s : sinks_) all = s->send(frames[i], t_unix_ns) && all;
    if (all) {
      ++sent;
      bump(frames_sent_);
    } else {
      bump(frames_failed_);
    }
  }
  return sent;
}

int Publisher::publish(const fusion::FusedPose& pose, int64_t t_unix_ns) {
  const uint8_t alive = alive_++;
  const Cycle cycle = encode_cycle(pose, cfg_.base_id, alive, cfg_.fd);
  int sent = send_all(cycle.data(), cycle.size(), t_unix_ns);
  // The pose frames' alive counter: a receiver matches the guidance to the pose of its cycle.
  if (guidance_source_ && guidance_source_(guidance_)) {
    const GuidanceCycle g = encode_guidance_cycle(guidance_, cfg_.base_id, alive, cfg_.fd);
    sent += send_all(g.data(), g.size(), t_unix_ns);
    bump(guidance_cycles_);
  }
  bump(cycles_);
  describe_sinks(clock::monotonic_ns());
  return sent;
}

void Publisher::describe_sinks(int64_t now_ns) {
  // The sentinel first: now_ns - INT64_MIN would overflow.
  if (described_ns_ != INT64_MIN && now_ns - described_ns_ < 1'000'000'000) return;
  std::unique_lock<std::mutex> lock(sinks_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return;  // a reader is copying them: next cycle
  sink_lines_.resize(sinks_.size());
  for (size_t i = 0; i < sinks_.size(); ++i) sink_lines_[i] = sinks_[i]->describe();
  described_ns_ = now_ns;
}

void Publisher::run() {
  const int64_t period_ns = static_cast<int64_t>(std::llround(1e9 / std::max(cfg_.rate_hz, 0.1)));
  int64_t next = clock::monotonic_ns();
  fusion::FusedPose pose;
  while (!stopping_.load(std::memory_order_relaxed)) {
    const int64_t now = clock::monotonic_ns();
    if (now < next) {
      const int64_t wait_ns = std::min<int64_t>(next - now, 50'000'000);
      const timespec ts{static_cast<time_t>(wait_ns / 1'000'000'000), static_cast<long>(wait_ns % 1'000'000'000)};
      pollfd p{wake_fd_, POLLIN, 0};
      ppoll(&p, 1, &ts, nullptr);
      continue;
    }
    next += period_ns;
    if (now - next > period_ns) {  // far behind (suspended, overloaded): skip, do not burst
      bump(overruns_);
      next = now + period_ns;
    }
    if (pose_source_ && pose_source_(pose)) {
      publish(pose, clock::unix_ns());
    } else {
      bump(cycles_without_pose_);
      describe_sinks(now);
    }
  }
  uint64_t v;
  [[maybe_unused]] ssize_t n = ::read(wake_fd_, &v, sizeof v);
}

void Publisher::stop() {
  stopping_.store(true, std::memory_order_relaxed);
  const uint64_t one = 1;
  if (wake_fd_ >= 0) [[maybe_unused]] ssize_t n = ::write(wake_fd_, &one, sizeof one);
}

PublisherStatus Publisher::status() const {
  PublisherStatus st;
  st.cycles = cycles_.load(std::memory_order_relaxed);
  st.cycles_without_pose = cycles_without_pose_.load(std::memory_order_relaxed);
  st.guidance_cycles = guidance_cycles_.load(std::memory_order_relaxed);
  st.frames_sent = frames_sent_.load(std::memory_order_relaxed);
  st.frames_failed = frames_failed_.load(std::memory_order_relaxed);
  st.overruns = overruns_.load(std::memory_order_relaxed);
  std::lock_guard<std::mutex> lock(sinks_mutex_);
  st.sinks = sink_lines_;
  return st;
}

}  // namespace rhpos::can
