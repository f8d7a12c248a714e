// Steady-state allocation count of the daemon's queue and pose-publication mechanics, with the
// malloc hook of malloc_hook.cpp linked in.

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

#include "daemon/alloc_probe.hpp"
#include "daemon/seqlock.hpp"
#include "daemon/spsc_queue.hpp"
#include "fusion/pose.hpp"
#include "perception/scan.hpp"

namespace rhpos::daemon {
namespace {

TEST(AllocProbe, TheHookCountsAllocationsOfCountedThreadsOnly) {
  std::vector<int>* leak_guard = new std::vector<int>(3);  // before counting: not counted
  alloc_probe::reset();
  EXPECT_TRUE(alloc_probe::hook_installed());
  std::thread([] {
    alloc_probe::count_this_thread(alloc_probe::kOther);
    std::vector<int> v(100);
    v[5] = 1;
    alloc_probe::count_this_thread(alloc_probe::kNone);
  }).join();
  EXPECT_GE(alloc_probe::allocations(), 1u) << "a vector in a counted thread must be seen";
  const uint64_t before = alloc_probe::allocations();
  std::vector<int> uncounted(100);
  EXPECT_EQ(alloc_probe::allocations(), before);
  delete leak_guard;
}

// Producer -> SPSC (swap) -> consumer -> seqlock -> reader, the shape of LiDAR -> perception ->
// fusion -> outputs. After warm-up, frames of varying size must cost no allocation at all.
TEST(AllocProbe, QueuesAndSeqlockDoNotAllocateInSteadyState) {
  constexpr uint64_t kWarmup = 64, kFrames = 20000;
  constexpr size_t kMaxPoints = 4000;
  SpscQueue<perception::Revolution, 8> revolutions;
  SpscQueue<fusion::FusedPose, 64> fixes;
  Seqlock<fusion::FusedPose> latest;
  std::atomic<uint64_t> produced{0}, consumed{0};
  std::atomic<bool> stop{false}, counting{false};
  alloc_probe::reset();

  std::thread producer([&] {
    perception::Revolution r;
    for (uint64_t i = 1; i <= kWarmup + kFrames; ++i) {
      if (i == kWarmup) {
        counting.store(true);
        alloc_probe::count_this_thread(alloc_probe::kOther);
      }
      r.index = i;
      r.points.clear();
      const size_t n = (i * 7919) % kMaxPoints;  // sizes vary; the largest appears during warm-up
      for (size_t k = 0; k < n; ++k) r.points.push_back(perception::LidarPoint{});
      if (i < kWarmup) r.points.resize(kMaxPoints);
      while (!revolutions.try_push_swap(r)) std::this_thread::yield();
      produced.fetch_add(1);
    }
    alloc_probe::count_this_thread(alloc_probe::kNone);
  });
  std::thread consumer([&] {
    perception::Revolution r;
    fusion::FusedPose fix, pose;
    uint64_t skipped = 0;
    while (!stop.load()) {
      alloc_probe::count_this_thread(counting.load() ? alloc_probe::kOther : alloc_probe::kNone);
      if (revolutions.pop_newest_swap(r, skipped)) {
        fix.sequence = r.index;
        fix.x_m = static_cast<double>(r.points.size());
        fixes.try_push(fix);
        consumed.fetch_add(1 + skipped);
      }
      while (fixes.try_pop(pose)) latest.store(pose);
      if (!r.points.empty() || skipped == 0) std::this_thread::yield();
    }
    alloc_probe::count_this_thread(alloc_probe::kNone);
  });
  std::thread reader([&] {
    uint64_t last = 0;
    while (!stop.load()) {
      alloc_probe::count_this_thread(counting.load() ? alloc_probe::kOther : alloc_probe::kNone);
      const auto p = latest.load();
      EXPECT_GE(p.sequence, last);
      last = p.sequence;
      std::this_thread::yield();
    }
    alloc_probe::count_this_thread(alloc_probe::kNone);
  });
  producer.join();
  while (consumed.load() < produced.load()) std::this_thread::yield();
  stop.store(true);
  consumer.join();
  reader.join();
  EXPECT_EQ(produced.load(), kWarmup + kFrames);
  EXPECT_EQ(latest.load().sequence, kWarmup + kFrames) << "the newest frame reaches the output";
  EXPECT_EQ(alloc_probe::allocations(), 0u) << "allocations per frame: "
                                            << static_cast<double>(alloc_probe::allocations()) / kFrames;
}

}  // namespace
}  // namespace rhpos::daemon
