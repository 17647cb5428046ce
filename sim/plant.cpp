#include "sim/plant.h"

#include <array>
#include <cmath>

namespace tvs::sim {

Plant::Plant(const PlantParams& params)
    : params_(ApplyFrictionSpread(params)),
      motor_(params_.motor),
      bridge_(params_.bridge),
      friction_(params_.friction),
      encoder_(params_.encoder) {
  GW_CHECK(ValidatePlantParams(params_).has_value());
  // Above this speed the Stribeck excess is below e^−36 ≈ 2e−16 of itself: friction is
  // exactly Coulomb in double precision, so a whole sample is one linear ZOH step.
  const Friction::Params& f = params_.friction;
  fast_min_speed_rad_per_s_ =
      std::max(f.stribeck_speed_rad_per_s * std::pow(36.0, 1.0 / f.stribeck_exponent),
               f.stick_band_rad_per_s);
}

void Plant::Discretise(double dt_s) {
  // Per thread, the discretisations of the last few parameter sets (every input of
  // ComputeDiscretisation() is in the key): `lm629-sim experiment` builds a fresh axis per
  // move with one of five friction draws (b is in the motor's matrix), and its ≈ 40 matrix
  // exponentials per plant were 41 % of the experiment's instructions. The values are those
  // the computation gives, so the results are bit-identical with or without a hit.
  struct Entry {
    DcMotor::Params motor;
    double rb = 0.0;
    int substeps = 0;
    double dt_s = 0.0;  // 0 = empty slot
    DcMotor::Zoh sub_0, sub_rb, whole_rb;
    std::vector<SlipSegment> slip_segments;
  };
  static constexpr int kEntries = 8;
  thread_local std::array<Entry, kEntries> cache;
  thread_local int next = 0;
  const DcMotor::Params& motor = motor_.params();
  const double rb = params_.bridge.drop_slope_Ohm;
  const int substeps = params_.substeps_per_sample;
  for (const Entry& e : cache) {
    if (e.dt_s == dt_s && e.rb == rb && e.substeps == substeps && e.motor == motor) {
      sub_0_ = e.sub_0;
      sub_rb_ = e.sub_rb;
      whole_rb_ = e.whole_rb;
      slip_segments_ = e.slip_segments;
      zoh_dt_s_ = dt_s;
      return;
    }
  }
  ComputeDiscretisation(dt_s);
  Entry& e = cache[static_cast<size_t>(next)];
  next = (next + 1) % kEntries;
  e = Entry{motor, rb, substeps, dt_s, sub_0_, sub_rb_, whole_rb_, slip_segments_};
}

void Plant::ComputeDiscretisation(double dt_s) {
  // Copied, not referenced: the motor's cache is small and a later lookup may reuse a slot.
  const double rb = params_.bridge.drop_slope_Ohm;
  const double h = dt_s / params_.substeps_per_sample;
  sub_0_ = motor_.Discretised(h, 0.0);
  sub_rb_ = motor_.Discretised(h, rb);
  whole_rb_ = motor_.Discretised(dt_s, rb);
  // Slip segments of every length m = 1..n sub-steps if n is small (a sample can then be split
  // at a reversal), else only the whole sample.
  const int n = params_.substeps_per_sample;
  slip_segments_.clear();
  for (int m = n <= kMaxSplitSubsteps ? 1 : n; m <= n; ++m) {
    SlipSegment seg;
    const double length_s = m * h;
    seg.zoh = motor_.Discretised(length_s, rb);
    seg.ramp_load = motor_.RampGamma(length_s, length_s, rb).col(1);
    for (int j = 1; j < m; ++j) {
      const double t = j * h;
      const DcMotor::Zoh& d = motor_.Discretised(t, rb);
      const Eigen::Matrix<double, 3, 2> ramp = motor_.RampGamma(t, length_s, rb);
      GW_CHECK(d.phi(1, 2) == 0.0);
      seg.phi_i.push_back(d.phi(1, 0));
      seg.phi_w.push_back(d.phi(1, 1));
      seg.gamma_v.push_back(d.gamma(1, 0));
      seg.gamma_t.push_back(d.gamma(1, 1));
      seg.ramp_t.push_back(ramp(1, 1));
    }
    slip_segments_.push_back(std::move(seg));
  }
  zoh_dt_s_ = dt_s;
}

int Plant::TrySlipSegment(const SlipSegment& seg, const PwmInput& pwm) {
  // Only with the motor driven (the caller checks motor_off).
  Eigen::Vector3d& x = motor_.mutable_state().x;
  const double i0 = x(0);
  const double w0 = x(1);
  const Friction::Params& f = params_.friction;
  if (std::abs(w0) < f.stick_band_rad_per_s || std::abs(w0) >= fast_min_speed_rad_per_s_) {
    return -1;
  }
  const double s = pwm.negative ? -1.0 : 1.0;
  const bool zero_duty = bridge_.Duty(pwm) == 0.0;
  if (!zero_duty && s * i0 < 0.0) {
    return -1;
  }
  const HBridge::Output bridge = bridge_.Drive(pwm, i0, 0.0);
  if (bridge.series_Ohm != seg.zoh.series_Ohm) {
    return -1;
  }
  const Eigen::Vector3d before = x;
  const double t0 = friction_.SlipTorque(w0) + load_Nm_;
  motor_.StepWith(seg.zoh, bridge.source_V, t0);  // predictor: T held at T(ω0)
  // If the predictor reverses, T(ω1) has the other sign: the ramp is then only used to find
  // roughly where ω leaves its sign; the caller's shorter segment re-checks everything.
  // Corrector, twice: T ramps from T(ω0) to T(ω1) with ω1 from the previous estimate. The
  // second pass halves the mean one-sample speed error on hunting (PlantSlipPath test).
  const Eigen::Vector3d predicted = x;
  double dt = friction_.SlipTorque(x(1)) + load_Nm_ - t0;
  x = predicted + seg.ramp_load * dt;
  dt = friction_.SlipTorque(x(1)) + load_Nm_ - t0;
  x = predicted + seg.ramp_load * dt;
  // ω at every inner sub-step instant and at the end, signed along ω0: all must stay > 0 and
  // ≥ the stick band. The common case (all fine) is one branch-free pass.
  const double band = f.stick_band_rad_per_s;
  const double sw = w0 > 0.0 ? 1.0 : -1.0;
  const size_t rows = seg.phi_i.size();
  const double* pi = seg.phi_i.data();
  const double* pw = seg.phi_w.data();
  const double* gv = seg.gamma_v.data();
  const double* gt = seg.gamma_t.data();
  const double* rt = seg.ramp_t.data();
  const double v = bridge.source_V;
  const auto speed_at = [&](size_t j) {
    return sw * (pi[j] * i0 + pw[j] * w0 + gv[j] * v + gt[j] * t0 + rt[j] * dt);
  };
  double min_speed = sw * x(1);
  for (size_t j = 0; j < rows; ++j) {
    min_speed = std::min(min_speed, speed_at(j));
  }
  int first_bad = 0;
  if (!(min_speed > 0.0 && min_speed >= band)) {
    first_bad = static_cast<int>(rows) + 1;
    for (size_t j = 0; j < rows; ++j) {
      const double w = speed_at(j);
      if (!(w > 0.0 && w >= band)) {
        first_bad = static_cast<int>(j) + 1;
        break;
      }
    }
  }
  if (first_bad == 0 && !zero_duty && s * x(0) < 0.0) {
    x = before;
    return -1;
  }
  if (first_bad != 0) {
    x = before;
    return first_bad;
  }
  stuck_ = false;
  voltage_V_ = bridge.TerminalVoltage(x(0));
  return 0;
}

// Inline into Step(): it is the per-sample fast path. It computes the candidate end state
// aside and commits it only if valid, so a rejected attempt has nothing to restore.
[[gnu::always_inline]] inline bool Plant::TryWholeSample(double dt_s, const PwmInput& pwm) {
  if (!params_.whole_sample_fast_path || pwm.motor_off) {
    return false;
  }
  Eigen::Vector3d& x = motor_.mutable_state().x;
  const double s = pwm.negative ? -1.0 : 1.0;
  const double i0 = x(0);
  const double w0 = x(1);
  // With duty 0 the bridge is a plain short (−Rb·i) for either current sign, so the model is
  // linear whatever the current does; otherwise a current against the drive means diode
  // conduction in the on-time, which is sub-stepped.
  const bool zero_duty = bridge_.Duty(pwm) == 0.0;
  if (!zero_duty && s * i0 < 0.0) {
    return false;
  }
  const double kt = params_.motor.torque_constant_Nm_per_A;
  const HBridge::Output bridge = bridge_.Drive(pwm, i0, 0.0);
  if (w0 == 0.0) {
    // Held by stiction: the current moves monotonically (one exponential) from i0 towards
    // source/(R + Rb), so the sub-stepped model sticks in every sub-step exactly when both end
    // points are within static friction. The result is then identical to it.
    const Friction::Decision start = friction_.Evaluate(0.0, kt * i0 - load_Nm_);
    if (!start.stuck) {
      return false;
    }
    const double i1 = motor_.LockedCurrentWith(WholeZoh(dt_s, bridge.series_Ohm), bridge.source_V);
    if (!friction_.Evaluate(0.0, kt * i1 - load_Nm_).stuck || (!zero_duty && s * i1 < 0.0)) {
      return false;
    }
    x(0) = i1;
    x(1) = 0.0;  // as StepLockedWith (w0 may be −0.0)
    stuck_ = true;
  } else {
    if (std::abs(w0) < fast_min_speed_rad_per_s_) {
      return false;
    }
    const double coulomb_Nm = w0 > 0.0 ? params_.friction.coulomb_Nm : -params_.friction.coulomb_Nm;
    const Eigen::Vector3d next =
        motor_.NextWith(WholeZoh(dt_s, bridge.series_Ohm), bridge.source_V, coulomb_Nm + load_Nm_);
    // The linear step is valid if current and speed kept their signs and the speed stayed
    // clear of the Stribeck region; checked at the end point, otherwise redo sub-stepped.
    if ((!zero_duty && s * next(0) < 0.0) || next(1) * w0 <= 0.0 ||
        std::abs(next(1)) < fast_min_speed_rad_per_s_) {
      return false;
    }
    x = next;
    stuck_ = false;
  }
  voltage_V_ = bridge.TerminalVoltage(x(0));
  ++whole_sample_steps_;
  return true;
}

PlantOutput Plant::Step(double dt_s, const PwmInput& pwm) {
  GW_CHECK(dt_s > 0.0);
  if (dt_s != zoh_dt_s_) [[unlikely]] {
    Discretise(dt_s);
  }
  if (TryWholeSample(dt_s, pwm)) [[likely]] {
    const Encoder::Reading reading = encoder_.Update(angle_rad());
    return PlantOutput{reading.counts, reading.index_counts};
  }
  return StepSubstepped(pwm);
}

// Out of line so the fast path above keeps its registers (no spills for this loop).
[[gnu::noinline]] PlantOutput Plant::StepSubstepped(const PwmInput& pwm) {
  PlantOutput out;
  const int n = params_.substeps_per_sample;
  const bool slip = slip_path_ && params_.whole_sample_fast_path && !pwm.motor_off;
  const bool split = slip && n <= kMaxSplitSubsteps;
  bool slipped = false;
  int k = 0;
  while (k < n) {
    if (slip && (k == 0 || split)) {
      // The rest of the sample as one slip segment; if ω leaves its sign or enters the stick
      // band at sub-step instant j, the segment up to instant j − 1 instead, then one
      // sub-step (the one that stops or sticks the shaft, as the sub-stepped model does).
      const int m = n - k;
      const int r = TrySlipSegment(slip_segments_[split ? m - 1 : 0], pwm);
      int done = r == 0 ? m : 0;
      if (r > 1 && split && TrySlipSegment(slip_segments_[r - 2], pwm) == 0) {
        done = r - 1;
      }
      if (done > 0) {
        AddIndex(encoder_.Update(angle_rad()), out);  // θ is monotone within a segment
        k += done;
        slipped = true;
        if (k == n) {
          break;
        }
      }
    }
    SubStep(pwm, out);
    ++k;
  }
  if (slipped) {
    ++slip_sample_steps_;
  }
  out.encoder_counts = encoder_.counts();
  return out;
}

void Plant::SubStep(const PwmInput& pwm, PlantOutput& out) {
  const double kt = params_.motor.torque_constant_Nm_per_A;
  const double ke = params_.motor.back_emf_constant_V_s_per_rad;
  Eigen::Vector3d& x = motor_.mutable_state().x;
  {
    const double i0 = x(0);
    const double w0 = x(1);
    const HBridge::Output bridge = bridge_.Drive(pwm, i0, ke * w0);
    const Friction::Decision friction = friction_.Evaluate(w0, kt * i0 - load_Nm_);
    const double load_Nm = friction.torque_Nm + load_Nm_;
    double source_V = bridge.source_V;
    // Whether the current ends the sub-step at exactly zero (terminals floating).
    bool zero_current = bridge.conduction == HBridge::Conduction::kOpen;
    if (zero_current && !friction.stuck) {
      // Floating terminals: no current flows, whatever the back-EMF does in the sub-step.
      source_V = motor_.VoltageToReachCurrentWith(sub_0_, 0.0, load_Nm);
    }
    const DcMotor::Zoh& zoh = bridge.series_Ohm == 0.0 ? sub_0_ : sub_rb_;
    if (friction.stuck) {
      motor_.StepLockedWith(zoh, source_V);
      // Locked, the decay is a plain exponential towards −(Vs + 2·VF)/R; it stops at zero.
      zero_current = zero_current ||
                     (bridge.conduction == HBridge::Conduction::kDiodeDecay && i0 * x(0) <= 0.0);
    } else {
      const Eigen::Vector3d before = x;
      motor_.StepWith(zoh, source_V, load_Nm);
      if (bridge.conduction == HBridge::Conduction::kDiodeDecay && i0 * x(0) <= 0.0) {
        // The diodes block a reversed current: the decay ended inside this sub-step. Redo it
        // with the voltage that ends it at i = 0; holding the full −(Vs + 2·VF) to the end
        // would drive a reversed current pulse (up to ~1 A at speed) and brake the shaft.
        x = before;
        source_V = motor_.VoltageToReachCurrentWith(sub_0_, 0.0, load_Nm);
        motor_.StepWith(sub_0_, source_V, load_Nm);
        zero_current = true;
      }
      // Friction stops a shaft, it never turns it round (Karnopp). A real
      // reversal by drive torque resumes from ω = 0 in the next sub-step (32 µs later).
      if ((w0 > 0.0 && x(1) < 0.0) || (w0 < 0.0 && x(1) > 0.0)) {
        x(1) = 0.0;
      }
    }
    if (zero_current) {
      x(0) = 0.0;  // exact up to round-off already; make it exactly zero
    }
    AddIndex(encoder_.Update(x(2)), out);
    voltage_V_ = zero_current ? source_V : bridge.TerminalVoltage(x(0));
    stuck_ = friction.stuck;
  }
}

void Plant::Reset(double angle_rad, double speed_rad_per_s) {
  motor_.mutable_state().x = Eigen::Vector3d(0.0, speed_rad_per_s, angle_rad);
  encoder_.Reset(angle_rad);
  stuck_ = false;
}

}  // namespace tvs::sim
