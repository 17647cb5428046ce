// Incremental quadrature encoder with index: maxon ENX 16 EASY, 1024 lines → 4096 counts/rev
// with ×4 decoding (maxon ENX 16 EASY data, S2 and S4 in docs/simulator.md "Sources").
#pragma once

#include <cstdint>
#include <optional>
#include <random>

namespace tvs::sim {

class Encoder {
 public:
  struct Params {
    int lines_per_rev = 1024;  // pulses per channel per turn [src S2, S4]
    // Count (0..counts_per_rev-1 within a turn) whose quadrature state carries the index
    // pulse. The index is one count wide and fires once per revolution. [assumed] 0.
    int index_count = 0;
    // Gaussian angle noise before quantisation, in counts (standard deviation). 0 = none;
    // otherwise drawn from a mt19937_64 seeded with `noise_seed`, so runs are reproducible.
    double noise_std_counts = 0.0;
    uint64_t noise_seed = 0;

    friend bool operator==(const Params&, const Params&) = default;
  };

  /// What the chip sees after an update.
  struct Reading {
    int32_t counts = 0;  // quadrature count, wraps modulo 2^32 like the LM629's register
    // Set when the shaft entered the index state during this update (either direction);
    // holds that state's count. If several revolutions passed, the last one.
    std::optional<int32_t> index_counts;
  };

  Encoder();
  explicit Encoder(const Params& params, double angle_rad = 0.0);

  int counts_per_rev() const { return 4 * params_.lines_per_rev; }

  /// Count for an angle: floor(θ·N/2π), so the count changes exactly at multiples of one
  /// count in both directions (θ = −0.1 count → −1, not 0). No noise.
  int64_t CountsAt(double angle_rad) const;

  /// Moves the encoder to `angle_rad` and reports the count and any index passage between
  /// the previous and this count. The index is found arithmetically from the two counts, so
  /// any step size works (motion reversing between two updates is not seen, as on hardware
  /// sampled that slowly).
  /// Inline fast case: without noise, an angle inside the present count is a multiply and two
  /// compares (u ∈ [count, count + 1) ⇔ floor(u) = count, exact in double for |count| < 2^52).
  Reading Update(double angle_rad) {
    if (noise_free_) {
      const double u = angle_rad * counts_per_rad_;
      if (u >= count_low_ && u < count_low_ + 1.0) {
        return Reading{counts(), std::nullopt};
      }
    }
    return UpdateCountChanged(angle_rad);
  }

  /// Puts the encoder at `angle_rad` without reporting an index.
  void Reset(double angle_rad);

  int32_t counts() const { return static_cast<int32_t>(static_cast<uint32_t>(count_)); }

 private:
  int64_t NoisyCounts(double angle_rad);
  Reading UpdateCountChanged(double angle_rad);

  // Largest index state (index_count + k·n) ≤ count_. Kept up to date so that Update() needs
  // no 64-bit division unless a whole revolution boundary is crossed (the hot path).
  void RecomputeIndexBelow();

  Params params_;
  int64_t count_ = 0;
  int64_t index_below_ = 0;
  double count_low_ = 0.0;  // count_ as a double (kept in step with count_)
  double counts_per_rad_ = 0.0;
  bool noise_free_ = true;
  std::mt19937_64 rng_;
};

}  // namespace tvs::sim
