#include "daemon/seqlock.hpp"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

#include "fusion/pose.hpp"

namespace rhpos::daemon {
namespace {

TEST(Seqlock, StoresAndLoadsTheWholeValue) {
  Seqlock<fusion::FusedPose> s;
  EXPECT_EQ(s.version(), 0u);
  EXPECT_EQ(s.load().sequence, 0u);
  fusion::FusedPose p;
  p.x_m = 1.5;
  p.yaw_deg = -12.25;
  p.status = fusion::kStatusFusedValid;
  p.sequence = 7;
  s.store(p);
  EXPECT_EQ(s.version(), 1u);
  const auto q = s.load();
  EXPECT_EQ(q.x_m, 1.5);
  EXPECT_EQ(q.yaw_deg, -12.25);
  EXPECT_EQ(q.status, fusion::kStatusFusedValid);
  EXPECT_EQ(q.sequence, 7u);
}

// One writer, three readers: a reader never sees a torn pose (every field derives from the same
// sequence number) and never sees the sequence go backwards.
TEST(SeqlockStress, ReadersNeverSeeATornOrOlderValue) {
  constexpr uint64_t kWrites = 300000;
  Seqlock<fusion::FusedPose> s;
  std::atomic<bool> done{false};
  std::atomic<uint64_t> reads{0};
  std::vector<std::thread> readers;
  std::atomic<int> failures{0};
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&] {
      uint64_t last = 0, n = 0;
      while (!done.load(std::memory_order_acquire)) {
        const auto p = s.load();
        if (p.sequence == 0) continue;  // nothing stored yet: the all-zero value
        const double k = static_cast<double>(p.sequence);
        if (p.x_m != k || p.y_m != 2 * k || p.z_m != -k || p.std_z_m != k + 0.5 ||
            p.status != static_cast<uint32_t>(p.sequence & 0xff) || p.sequence < last)
          failures.fetch_add(1);
        last = p.sequence;
        ++n;
      }
      reads.fetch_add(n);
    });
  }
  fusion::FusedPose p;
  for (uint64_t i = 1; i <= kWrites; ++i) {
    const double k = static_cast<double>(i);
    p.x_m = k;
    p.y_m = 2 * k;
    p.z_m = -k;
    p.std_z_m = k + 0.5;
    p.status = static_cast<uint32_t>(i & 0xff);
    p.sequence = i;
    s.store(p);
  }
  done.store(true, std::memory_order_release);
  for (auto& t : readers) t.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_GT(reads.load(), 0u);
  EXPECT_EQ(s.load().sequence, kWrites);
  EXPECT_EQ(s.version(), kWrites);
}

}  // namespace
}  // namespace rhpos::daemon
