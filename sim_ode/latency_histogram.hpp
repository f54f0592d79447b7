// The node's timing histogram: durations in 1 us bins up to Bins us and one overflow bin (its value is
// the max), the same binning and percentile rule as the runtime's flight_histogram
// (runtime/flight/flight_supervisor.c, 5000 bins), so that the two sides' p50/p99/p99.9 read alike: a
// percentile is its bin's upper edge. Fixed size, no heap; header-only so that tests/sim can drive it.
#pragma once
#include <cstdint>
#include <cstring>

namespace ffm_node {

template <int Bins = 5000>
class Histogram {
 public:
  static constexpr int kBins = Bins;

  void clear() {
    max_us_ = 0.0;
    count_ = 0;
    std::memset(bins_, 0, sizeof bins_);
  }
  void add(double us) {
    if (!(us >= 0.0)) us = 0.0;  // a NaN or a clock step backwards counts as 0
    if (us > max_us_) max_us_ = us;
    const int bin = us >= static_cast<double>(kBins) ? kBins : static_cast<int>(us);
    ++bins_[bin];
    ++count_;
  }
  void add(const Histogram& o) {
    for (int b = 0; b <= kBins; ++b) bins_[b] += o.bins_[b];
    count_ += o.count_;
    if (o.max_us_ > max_us_) max_us_ = o.max_us_;
  }
  int64_t count() const { return count_; }
  double max_us() const { return max_us_; }
  // p in [0, 1]; 0 when empty
  double percentile_us(double p) const {
    if (count_ == 0) return 0.0;
    if (p < 0.0) p = 0.0;
    if (p > 1.0) p = 1.0;
    int64_t need = static_cast<int64_t>(p * static_cast<double>(count_) + 0.999999);
    if (need < 1) need = 1;
    int64_t seen = 0;
    for (int b = 0; b <= kBins; ++b) {
      seen += bins_[b];
      if (seen >= need) return b == kBins ? max_us_ : static_cast<double>(b + 1);
    }
    return max_us_;
  }

 private:
  double max_us_ = 0.0;
  int64_t count_ = 0;
  uint32_t bins_[kBins + 1] = {};
};

using LatencyHistogram = Histogram<5000>;   // state -> command, release jitter: 5 ms of 1 us bins
using StepHistogram = Histogram<100000>;    // one integration step: up to 100 ms (4 ms nominal, more under load)

}  // namespace ffm_node
