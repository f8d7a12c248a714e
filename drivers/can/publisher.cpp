#include "drivers/can/publisher.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "config/logging.hpp"
#include "drivers/can/frame_codec.hpp"

namespace rhpos::can {
namespace {

int64_t clock_ns(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

Publisher::Publisher(const config::Can& cfg, PoseSource pose, std::vector<FrameSink*> sinks)
    : cfg_(cfg), pose_source_(std::move(pose)), sinks_(std::move(sinks)) {
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
}

Publisher::~Publisher() {
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

int Publisher::publish(const fusion::FusedPose& pose, int64_t t_unix_ns) {
  const Cycle cycle = encode_cycle(pose, cfg_.base_id, alive_++, cfg_.fd);
  int sent = 0;
  for (const auto& f : cycle) {
    bool all = true;
    for (auto* s : sinks_) all = s->send(f, t_unix_ns) && all;
    if (all) {
      ++sent;
      ++working_.frames_sent;
    } else {
      ++working_.frames_failed;
    }
  }
  ++working_.cycles;
  snapshot();
  return sent;
}

void Publisher::snapshot() {
  working_.sinks.clear();
  for (auto* s : sinks_) working_.sinks.push_back(s->describe());
  std::lock_guard<std::mutex> lock(mutex_);
  shared_ = working_;
}

void Publisher::run() {
  const int64_t period_ns = static_cast<int64_t>(std::llround(1e9 / std::max(cfg_.rate_hz, 0.1)));
  int64_t next = clock_ns(CLOCK_MONOTONIC);
  fusion::FusedPose pose;
  while (!stopping_.load(std::memory_order_relaxed)) {
    const int64_t now = clock_ns(CLOCK_MONOTONIC);
    if (now < next) {
      const int64_t wait_ns = std::min<int64_t>(next - now, 50'000'000);
      const timespec ts{static_cast<time_t>(wait_ns / 1'000'000'000), static_cast<long>(wait_ns % 1'000'000'000)};
      pollfd p{wake_fd_, POLLIN, 0};
      ppoll(&p, 1, &ts, nullptr);
      continue;
    }
    next += period_ns;
    if (now - next > period_ns) {  // far behind (suspended, overloaded): skip, do not burst
      ++working_.overruns;
      next = now + period_ns;
    }
    if (pose_source_ && pose_source_(pose)) {
      publish(pose, clock_ns(CLOCK_REALTIME));
    } else {
      ++working_.cycles_without_pose;
      snapshot();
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
  std::lock_guard<std::mutex> lock(mutex_);
  return shared_;
}

}  // namespace rhpos::can
