#pragma once
/// The latest value of a trivially copyable type (the fused pose), written by one thread and read
/// by any number (Modbus, CAN, status) without locks: a sequence lock.
///
/// The value is held in relaxed atomic 64-bit words, so a reader that races with the writer reads
/// a torn copy that the sequence check then rejects, and no access is a data race in the C++ memory
/// model (ThreadSanitizer agrees). No standalone fences (after H.-J. Boehm, "Can seqlocks get along
/// with programming language memory models?", MSPC 2012): the writer's word stores are releases, so
/// a reader whose acquire load sees a word of a newer write also sees that write's odd sequence
/// number on its re-check. On x86-64 these are plain moves.
/// The writer never waits; a reader retries only while a write is in progress (a few ns).

#include <atomic>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace rhpos::daemon {

template <class T>
class Seqlock {
  static_assert(std::is_trivially_copyable_v<T>, "Seqlock holds trivially copyable values only");
  static constexpr size_t kWords = (sizeof(T) + sizeof(uint64_t) - 1) / sizeof(uint64_t);

 public:
  /// Single writer.
  void store(const T& value) {
    uint64_t words[kWords] = {};
    std::memcpy(words, &value, sizeof(T));
    const uint64_t seq = seq_.load(std::memory_order_relaxed);
    seq_.store(seq + 1, std::memory_order_relaxed);  // odd: a write is in progress
    for (size_t i = 0; i < kWords; ++i) words_[i].store(words[i], std::memory_order_release);
    seq_.store(seq + 2, std::memory_order_release);
  }

  /// One attempt; false when a write was in progress (nothing is written to `out` then).
  bool try_load(T& out) const {
    uint64_t words[kWords];
    const uint64_t before = seq_.load(std::memory_order_acquire);
    if (before & 1) return false;
    for (size_t i = 0; i < kWords; ++i) words[i] = words_[i].load(std::memory_order_acquire);
    if (seq_.load(std::memory_order_relaxed) != before) return false;
    std::memcpy(&out, words, sizeof(T));
    return true;
  }

  /// The latest complete value (a default-constructed T before the first store).
  T load() const {
    T out{};
    while (!try_load(out)) {
    }
    return out;
  }

  /// How many values were stored so far.
  uint64_t version() const { return seq_.load(std::memory_order_acquire) / 2; }

 private:
  alignas(64) std::atomic<uint64_t> seq_{0};
  std::atomic<uint64_t> words_[kWords] = {};
};

}  // namespace rhpos::daemon
