#pragma once
/// Latency from the last UDP packet of a revolution to the pose that includes it being published
/// (the Modbus server reads the published pose per request, so that is when the new pose is in its
/// registers). A lock-free histogram: the fusion thread records, anyone reads.

#include <array>
#include <atomic>
#include <cstdint>

namespace rhpos::daemon {

class LatencyHistogram {
 public:
  static constexpr int64_t kBinNs = 10'000;  ///< 10 us bins
  static constexpr size_t kBins = 10'000;    ///< up to 100 ms; longer ones land in the last bin

  void record(int64_t latency_ns) {
    if (latency_ns < 0) latency_ns = 0;
    size_t bin = static_cast<size_t>(latency_ns / kBinNs);
    if (bin >= kBins) bin = kBins - 1;
    bins_[bin].fetch_add(1, std::memory_order_relaxed);
    count_.fetch_add(1, std::memory_order_relaxed);
    int64_t max = max_ns_.load(std::memory_order_relaxed);
    while (latency_ns > max && !max_ns_.compare_exchange_weak(max, latency_ns, std::memory_order_relaxed)) {
    }
  }

  uint64_t count() const { return count_.load(std::memory_order_relaxed); }
  int64_t max_ns() const { return max_ns_.load(std::memory_order_relaxed); }

  /// The q-quantile (0..1), upper edge of its bin, in ns; 0 when empty.
  int64_t quantile_ns(double q) const {
    const uint64_t n = count();
    if (n == 0) return 0;
    const uint64_t rank = static_cast<uint64_t>(q * static_cast<double>(n - 1)) + 1;
    uint64_t seen = 0;
    for (size_t i = 0; i < kBins; ++i) {
      seen += bins_[i].load(std::memory_order_relaxed);
      if (seen >= rank) return static_cast<int64_t>(i + 1) * kBinNs;
    }
    return max_ns();
  }

  void reset() {
    for (auto& b : bins_) b.store(0, std::memory_order_relaxed);
    count_.store(0, std::memory_order_relaxed);
    max_ns_.store(0, std::memory_order_relaxed);
  }

 private:
  std::array<std::atomic<uint64_t>, kBins> bins_{};
  std::atomic<uint64_t> count_{0};
  std::atomic<int64_t> max_ns_{0};
};

}  // namespace rhpos::daemon
