// Brushed DC motor with rigidly coupled load (the TVS mirror), integrated with the exact
// zero-order-hold discretisation of its linear state-space model (docs/simulator.md "Equations").
// Shaped like moteus' fw/test/spmsm_motor_simulator.h: Params / State / Step (docs/architecture.md:
// the simulator implements the hardware's seams).
#pragma once

#include <Eigen/Dense>
#include <array>
#include <cstdint>

namespace tvs::sim {

class DcMotor {
 public:
  /// Defaults: maxon DCX 22 L, graphite brushes, 45.2 mNm/A winding ("Set A";
  /// source tags S1-S4: docs/simulator.md "Sources") plus an assumed 2 g·cm² mirror + hub.
  struct Params {
    double resistance_Ohm = 7.39;              // terminal resistance R [src S3; S4 has 7.25]
    double inductance_H = 7.46e-4;             // terminal inductance L, 0.746 mH [src S3]
    double torque_constant_Nm_per_A = 0.0452;  // kt, 45.2 mNm/A [src S1-S4]
    // ke = 1/kn with kn = 211 rpm/V [src S1]: 60 / (2π·211) = 0.045257 V·s/rad.
    double back_emf_constant_V_s_per_rad = 0.045257;
    // Rotor 8.85 g·cm² [src S2, S3] + mirror/hub 2 g·cm² [assumed] = 10.85 g·cm².
    double inertia_kg_m2 = 1.085e-6;
    // Linear (viscous) bearing/brush damping b ≈ 5e-7 N·m·s/rad [derived from S1's no-load current
    // against speed]. It lives here, in the linear model, because the ZOH treats it exactly; the
    // nonlinear friction (Coulomb, Stribeck, stiction) is sim::Friction's and enters as load
    // torque.
    double viscous_Nm_s_per_rad = 5.0e-7;

    friend bool operator==(const Params&, const Params&) = default;
  };

  /// x = [i, ω, θ].
  struct State {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    // x(0): armature current i [A], positive = positive torque.
    // x(1): shaft speed ω [rad/s].
    // x(2): shaft angle θ [rad], unwrapped (not reduced modulo 2π).
    double current_A() const { return x(0); }
    double speed_rad_per_s() const { return x(1); }
    double angle_rad() const { return x(2); }
  };

  /// The exact ZOH of one (step size, series resistance) pair: x⁺ = Φ·x + Γ·[v, T_load].
  struct Zoh {
    double dt_s = 0.0;  // 0 = unused cache slot
    double series_Ohm = 0.0;
    Eigen::Matrix3d phi;
    Eigen::Matrix<double, 3, 2> gamma;  // columns: voltage input, load-torque input
    double locked_decay = 0.0;          // exp(−dt·(R + series)/L) for StepLocked
  };

  DcMotor();
  explicit DcMotor(const Params& params);

  /// The cached discretisation for (dt_s, series_Ohm), computed on first use. The reference
  /// stays valid only until the next lookup of another pair (the cache is small): the plant
  /// copies the few it needs per sample size (Plant::Step's hot path looks nothing up).
  const Zoh& Discretised(double dt_s, double series_Ohm) { return Lookup(dt_s, series_Ohm); }

  /// For an input that ramps linearly over ramp_s, u(τ) = u0 + (u1 − u0)·τ/ramp_s (first-order
  /// hold), the state at t_s is x(t) = Φ(t)·x0 + Γ(t)·u0 + R(t)·(u1 − u0); this returns R(t_s)
  /// (columns: voltage, load torque), by van Loan's block exponential. Not cached: the plant
  /// computes it once per sample size. The plant's slip path ramps the friction torque with it.
  Eigen::Matrix<double, 3, 2> RampGamma(double t_s, double ramp_s, double series_Ohm) const;

  // The hot-path forms of Step / StepLocked / VoltageToReachCurrent with the discretisation
  // passed in (d must be Discretised(dt, series) of this motor). Same arithmetic, so the
  // same results to the last bit.
  void StepWith(const Zoh& d, double source_V, double load_Nm) {
    state_.x = NextWith(d, source_V, load_Nm);
  }
  void StepLockedWith(const Zoh& d, double source_V) {
    state_.x(0) = LockedCurrentWith(d, source_V);
    state_.x(1) = 0.0;
  }
  /// The state StepWith would reach, without changing the state (a caller that may reject
  /// the step then needs no copy to restore).
  Eigen::Vector3d NextWith(const Zoh& d, double source_V, double load_Nm) const {
    const Eigen::Vector2d u(source_V, load_Nm);
    return d.phi * state_.x + d.gamma * u;
  }
  /// The current StepLockedWith would reach, without changing the state.
  double LockedCurrentWith(const Zoh& d, double source_V) const {
    const double a = d.locked_decay;
    return state_.x(0) * a + (source_V / (params_.resistance_Ohm + d.series_Ohm)) * (1.0 - a);
  }
  /// d must have series_Ohm = 0.
  double VoltageToReachCurrentWith(const Zoh& d, double target_current_A, double load_Nm) const {
    // Γ(0,0) = ∫ Φ(0,0) dt / L > 0 for dt > 0, so the division is safe.
    return (target_current_A - d.phi.row(0).dot(state_.x) - d.gamma(0, 1) * load_Nm) /
           d.gamma(0, 0);
  }

  /// Advances the state by dt_s with the terminal voltage and the load torque held constant
  /// over the step (ZOH). Exact for the linear model for any dt_s, so no internal sub-steps are
  /// needed here: the sub-steps live in sim::Plant, where the bridge drop and friction (the
  /// nonlinear parts) are re-evaluated. load_Nm opposes positive motion: J·dω/dt = kt·i −
  /// b·ω − load. The discretised matrices are cached per dt_s (kCacheSize step sizes): the
  /// matrix exponential is computed only the first time a step size is seen.
  void Step(double dt_s, double voltage_V, double load_Nm) { Step(dt_s, voltage_V, load_Nm, 0.0); }

  /// As Step(), driven by a source behind a series resistance (the bridge's linear drop):
  /// terminal voltage = source_V − series_Ohm·i, treated exactly (the resistance goes into the
  /// state matrix). Cached per (dt_s, series_Ohm) pair.
  void Step(double dt_s, double source_V, double load_Nm, double series_Ohm);

  /// The constant terminal voltage that, held over a dt_s Step() with `load_Nm`, brings the
  /// current from the present state to exactly `target_current_A` (row 0 of x⁺ = Φx + Γu
  /// solved for v). The plant uses it to end a diode-decay or open-circuit sub-step at i = 0.
  double VoltageToReachCurrent(double dt_s, double target_current_A, double load_Nm);

  /// Advances dt_s with the shaft held still (stiction): only the current moves,
  /// i⁺ = i·a + (v/R')·(1 − a), a = exp(−dt·R'/L), R' = R + series_Ohm (exact);
  /// ω = 0, θ unchanged.
  void StepLocked(double dt_s, double source_V, double series_Ohm = 0.0);

  const Params& params() const { return params_; }
  const State& state() const { return state_; }
  /// Direct state access for the plant's constraints (stick, current clamp) and for tests.
  State& mutable_state() { return state_; }

  /// Motor torque kt·i [N·m] in the present state.
  double torque_Nm() const { return params_.torque_constant_Nm_per_A * state_.x(0); }

  /// How many matrix exponentials have been computed so far (the cache's misses).
  int discretisation_count() const { return discretisation_count_; }

  static constexpr int kCacheSize = 6;

 private:
  const Zoh& Lookup(double dt_s, double series_Ohm);

  Params params_;
  State state_;
  std::array<Zoh, kCacheSize> cache_{};
  int next_slot_ = 0;
  int last_hit_ = 0;
  int discretisation_count_ = 0;
};

}  // namespace tvs::sim
