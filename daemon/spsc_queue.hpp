#pragma once
/// Bounded lock-free single-producer single-consumer queue for the daemon's data path.
///
/// Layout: the producer's index and its cached copy of the consumer's index share one cache line,
/// the consumer's index and its cached copy of the producer's index another, so in steady state
/// each side touches the other's line only when its cached copy says the queue looks full/empty.
///
/// Slots are preallocated and exchanged by swap: `try_push_swap(item)` hands the filled buffer to
/// the queue and gives the producer back the slot's previous buffer (with its capacity), and
/// `try_pop_swap(out)` does the same for the consumer. Buffers therefore circulate between the two
/// threads and, once each has grown to the largest frame seen, nothing is allocated any more.
///
/// Overload policy (drop the oldest, count it). A producer of an SPSC queue cannot safely remove
/// the oldest element: the consumer may be reading it at that moment. So the dropping is split:
/// - the consumer takes the newest element with `pop_newest_swap`, skipping every older one that is
///   waiting, and counts those as `dropped_oldest` — a slow consumer always gets the freshest frame
///   and never works through a backlog;
/// - if the consumer stalls for longer than the queue's capacity, `try_push*` refuses the new
///   element and counts it in `refused`; the queue then holds the most recent `Capacity - 1` frames
///   before the stall, and the consumer's next `pop_newest_swap` skips the rest of them.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <utility>

namespace rhpos::daemon {

/// One cache line on x86-64 and most ARMv8 cores; a constant (not
/// std::hardware_destructive_interference_size) so the layout does not depend on compiler flags.
inline constexpr size_t kCacheLineBytes = 64;

template <class T, size_t Capacity>
class SpscQueue {
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "Capacity must be a power of two >= 2");

 public:
  /// Usable capacity: one slot stays free to tell full from empty.
  static constexpr size_t capacity() { return Capacity - 1; }

  /// Calls `f(T&)` on every slot: preallocates buffers before the threads start. Not thread-safe.
  template <class F>
  void for_each_slot(F&& f) {
    for (auto& s : slots_) f(s);
  }

  // --- producer side ---

  /// Swaps `item` into the queue; `item` receives a recycled buffer. False (and counted) when full.
  bool try_push_swap(T& item) {
    using std::swap;
    size_t tail;
    if (!reserve(tail)) return false;
    swap(slots_[tail & kMask], item);
    commit(tail);
    return true;
  }

  /// Copies `item` into the queue. False (and counted) when full.
  bool try_push(const T& item) {
    size_t tail;
    if (!reserve(tail)) return false;
    slots_[tail & kMask] = item;
    commit(tail);
    return true;
  }

  /// Lets `fill(T& slot)` write the element in place (e.g. assign points into the slot's buffer).
  template <class F>
  bool try_emplace(F&& fill) {
    size_t tail;
    if (!reserve(tail)) return false;
    fill(slots_[tail & kMask]);
    commit(tail);
    return true;
  }

  /// Elements refused because the queue was full.
  uint64_t refused() const { return refused_.load(std::memory_order_relaxed); }

  // --- consumer side ---

  /// Swaps the oldest waiting element into `out`; false when empty.
  bool try_pop_swap(T& out) {
    using std::swap;
    const size_t head = consumer_.head.load(std::memory_order_relaxed);
    if (!available(head)) return false;
    swap(out, slots_[head & kMask]);
    consumer_.head.store(head + 1, std::memory_order_release);
    return true;
  }

  /// Copies the oldest waiting element into `out`; false when empty.
  bool try_pop(T& out) {
    const size_t head = consumer_.head.load(std::memory_order_relaxed);
    if (!available(head)) return false;
    out = slots_[head & kMask];
    consumer_.head.store(head + 1, std::memory_order_release);
    return true;
  }

  /// The oldest waiting element, left in the queue (nullptr when empty); `pop()` removes it.
  const T* peek() {
    const size_t head = consumer_.head.load(std::memory_order_relaxed);
    return available(head) ? &slots_[head & kMask] : nullptr;
  }
  /// Removes the element `peek()` returned.
  void pop() { consumer_.head.store(consumer_.head.load(std::memory_order_relaxed) + 1, std::memory_order_release); }

  /// Swaps the newest waiting element into `out`, skipping (and counting) the older ones.
  /// Returns how many were skipped in `skipped`; false when empty.
  bool pop_newest_swap(T& out, uint64_t& skipped) {
    using std::swap;
    skipped = 0;
    const size_t head = consumer_.head.load(std::memory_order_relaxed);
    // Always look at the producer's index: the cached copy may be older than the newest element.
    const size_t tail = consumer_.cached_tail = producer_.tail.load(std::memory_order_acquire);
    if (tail == head) return false;
    const size_t newest = tail - 1;
    skipped = newest - head;
    swap(out, slots_[newest & kMask]);
    consumer_.head.store(tail, std::memory_order_release);
    if (skipped) dropped_oldest_.fetch_add(skipped, std::memory_order_relaxed);
    return true;
  }

  /// Elements the consumer skipped to take a newer one.
  uint64_t dropped_oldest() const { return dropped_oldest_.load(std::memory_order_relaxed); }

  /// Waiting elements; exact from either side's point of view only when the other side is idle.
  size_t size_approx() const {
    return producer_.tail.load(std::memory_order_acquire) - consumer_.head.load(std::memory_order_acquire);
  }

 private:
  static constexpr size_t kMask = Capacity - 1;

  // The producer's next index in `tail`; false (counted) when full.
  bool reserve(size_t& tail) {
    tail = producer_.tail.load(std::memory_order_relaxed);
    if (tail - producer_.cached_head >= Capacity - 1) {
      producer_.cached_head = consumer_.head.load(std::memory_order_acquire);
      if (tail - producer_.cached_head >= Capacity - 1) {
        refused_.fetch_add(1, std::memory_order_relaxed);
        return false;
      }
    }
    return true;
  }
  void commit(size_t tail) { producer_.tail.store(tail + 1, std::memory_order_release); }

  bool available(size_t head) {
    if (head == consumer_.cached_tail) {
      consumer_.cached_tail = producer_.tail.load(std::memory_order_acquire);
      if (head == consumer_.cached_tail) return false;
    }
    return true;
  }

  struct alignas(kCacheLineBytes) Producer {
    std::atomic<size_t> tail{0};  ///< next index to write; written by the producer only
    size_t cached_head = 0;       ///< producer's last view of consumer.head
  };
  struct alignas(kCacheLineBytes) Consumer {
    std::atomic<size_t> head{0};  ///< next index to read; written by the consumer only
    size_t cached_tail = 0;       ///< consumer's last view of producer.tail
  };

  Producer producer_;
  Consumer consumer_;
  alignas(kCacheLineBytes) std::atomic<uint64_t> refused_{0};         // producer's counter
  alignas(kCacheLineBytes) std::atomic<uint64_t> dropped_oldest_{0};  // consumer's counter
  alignas(kCacheLineBytes) std::array<T, Capacity> slots_{};
};

}  // namespace rhpos::daemon
