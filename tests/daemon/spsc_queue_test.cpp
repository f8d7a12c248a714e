#include "daemon/spsc_queue.hpp"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

#include "perception/scan.hpp"

namespace rhpos::daemon {
namespace {

TEST(SpscQueue, FifoOrderAndCapacity) {
  SpscQueue<int, 8> q;
  EXPECT_EQ(q.capacity(), 7u);
  for (int i = 0; i < 7; ++i) EXPECT_TRUE(q.try_push(i));
  EXPECT_FALSE(q.try_push(99));
  EXPECT_EQ(q.refused(), 1u);
  EXPECT_EQ(q.size_approx(), 7u);
  int v = -1;
  for (int i = 0; i < 7; ++i) {
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(q.try_pop(v));
  EXPECT_EQ(q.dropped_oldest(), 0u);
}

TEST(SpscQueue, PopNewestSkipsAndCountsTheOlder) {
  SpscQueue<int, 8> q;
  for (int i = 1; i <= 5; ++i) ASSERT_TRUE(q.try_push(i));
  int v = 0;
  uint64_t skipped = 0;
  ASSERT_TRUE(q.pop_newest_swap(v, skipped));
  EXPECT_EQ(v, 5);
  EXPECT_EQ(skipped, 4u);
  EXPECT_EQ(q.dropped_oldest(), 4u);
  EXPECT_FALSE(q.pop_newest_swap(v, skipped));
  EXPECT_EQ(skipped, 0u);
  ASSERT_TRUE(q.try_push(6));
  ASSERT_TRUE(q.pop_newest_swap(v, skipped));
  EXPECT_EQ(v, 6);
  EXPECT_EQ(skipped, 0u);
  EXPECT_EQ(q.dropped_oldest(), 4u);
}

TEST(SpscQueue, SwapRecyclesBuffersWithTheirCapacity) {
  SpscQueue<perception::Revolution, 4> q;
  q.for_each_slot([](perception::Revolution& r) { r.points.reserve(1000); });
  perception::Revolution produced, consumed;
  produced.points.reserve(1000);
  consumed.points.reserve(1000);
  for (uint64_t k = 0; k < 20; ++k) {
    produced.points.clear();
    produced.index = k;
    produced.points.resize(500 + k);
    ASSERT_TRUE(q.try_push_swap(produced));
    EXPECT_GE(produced.points.capacity(), 1000u) << "the producer got back a preallocated buffer";
    ASSERT_TRUE(q.try_pop_swap(consumed));
    EXPECT_EQ(consumed.index, k);
    EXPECT_EQ(consumed.points.size(), 500 + k);
  }
}

TEST(SpscQueue, WrapsAroundTheIndexSpaceInOrder) {
  SpscQueue<uint64_t, 4> q;
  uint64_t v = 0;
  for (uint64_t i = 0; i < 10000; ++i) {
    ASSERT_TRUE(q.try_push(i));
    ASSERT_TRUE(q.try_push(i + 1000000));
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, i);
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, i + 1000000);
  }
}

// Two threads: every element arrives exactly once, in order, when the producer retries on full.
TEST(SpscQueueStress, LosslessWhenTheProducerRetries) {
  constexpr uint64_t kCount = 2000000;
  SpscQueue<uint64_t, 64> q;
  std::thread producer([&] {
    for (uint64_t i = 1; i <= kCount; ++i)
      while (!q.try_push(i)) std::this_thread::yield();
  });
  uint64_t expected = 1, v = 0;
  while (expected <= kCount) {
    if (q.try_pop(v)) {
      ASSERT_EQ(v, expected);
      ++expected;
    } else {
      std::this_thread::yield();
    }
  }
  producer.join();
  EXPECT_FALSE(q.try_pop(v));
}

// Drop-oldest under overload: a slow consumer always gets a newer element than the last one, and
// delivered + skipped + refused accounts for every element produced.
TEST(SpscQueueStress, NewestPolicyAccountsForEveryElement) {
  constexpr uint64_t kCount = 500000;
  SpscQueue<perception::Revolution, 8> q;
  q.for_each_slot([](perception::Revolution& r) { r.points.reserve(16); });
  std::atomic<bool> done{false};
  std::atomic<uint64_t> last_accepted{0};
  std::thread producer([&] {
    perception::Revolution r;
    r.points.reserve(16);
    for (uint64_t i = 1; i <= kCount; ++i) {
      r.index = i;
      r.points.assign(1 + i % 16, perception::LidarPoint{});
      r.points[0].range_m = static_cast<float>(i % 1000);
      if (q.try_push_swap(r)) last_accepted.store(i, std::memory_order_relaxed);
    }
    done.store(true, std::memory_order_release);
  });
  perception::Revolution got;
  uint64_t delivered = 0, last = 0, skipped_total = 0, skipped = 0;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    if (q.pop_newest_swap(got, skipped)) {
      ASSERT_GT(got.index, last);
      ASSERT_EQ(got.points.size(), 1 + got.index % 16);
      ASSERT_EQ(got.points[0].range_m, static_cast<float>(got.index % 1000));
      last = got.index;
      ++delivered;
      skipped_total += skipped;
      if (delivered % 64 == 0) std::this_thread::yield();  // a consumer that is sometimes slow
    } else if (finished) {
      break;
    }
  }
  producer.join();
  EXPECT_EQ(last, last_accepted.load()) << "the newest accepted element is always delivered";
  EXPECT_EQ(skipped_total, q.dropped_oldest());
  EXPECT_EQ(delivered + q.dropped_oldest() + q.refused(), kCount);
}

}  // namespace
}  // namespace rhpos::daemon
