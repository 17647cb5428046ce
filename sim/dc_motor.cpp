#include "sim/dc_motor.h"

#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

#include "protocol/result.h"

namespace tvs::sim {

DcMotor::DcMotor() : DcMotor(Params{}) {}

DcMotor::DcMotor(const Params& params) : params_(params) {
  GW_CHECK(params_.resistance_Ohm > 0.0);
  GW_CHECK(params_.inductance_H > 0.0);
  GW_CHECK(params_.inertia_kg_m2 > 0.0);
}

const DcMotor::Zoh& DcMotor::Lookup(double dt_s, double series_Ohm) {
  // The last hit first (consecutive sub-steps mostly repeat it), then a plain scan: no
  // modulo in the loop, it is on the plant's hot path.
  {
    const Zoh& d = cache_[last_hit_];
    if (d.dt_s == dt_s && d.series_Ohm == series_Ohm) {
      return d;
    }
  }
  for (int k = 0; k < kCacheSize; ++k) {
    const Zoh& d = cache_[k];
    if (d.dt_s == dt_s && d.series_Ohm == series_Ohm) {
      last_hit_ = k;
      return d;
    }
  }
  // Van Loan: exp([[A, B], [0, 0]]·h) = [[Φ, Γ], [0, I]], exact for inputs held over h.
  const Params& p = params_;
  Eigen::Matrix<double, 5, 5> m = Eigen::Matrix<double, 5, 5>::Zero();
  const double r = p.resistance_Ohm + series_Ohm;
  m(0, 0) = -r / p.inductance_H;
  m(0, 1) = -p.back_emf_constant_V_s_per_rad / p.inductance_H;
  m(1, 0) = p.torque_constant_Nm_per_A / p.inertia_kg_m2;
  m(1, 1) = -p.viscous_Nm_s_per_rad / p.inertia_kg_m2;
  m(2, 1) = 1.0;
  m(0, 3) = 1.0 / p.inductance_H;    // input 0: terminal voltage
  m(1, 4) = -1.0 / p.inertia_kg_m2;  // input 1: load torque
  const Eigen::Matrix<double, 5, 5> e = (m * dt_s).exp();

  Zoh& slot = cache_[next_slot_];
  last_hit_ = next_slot_;
  next_slot_ = (next_slot_ + 1) % kCacheSize;
  slot.dt_s = dt_s;
  slot.series_Ohm = series_Ohm;
  slot.phi = e.topLeftCorner<3, 3>();
  slot.gamma = e.block<3, 2>(0, 3);
  slot.locked_decay = std::exp(-dt_s * r / p.inductance_H);
  ++discretisation_count_;
  return slot;
}

Eigen::Matrix<double, 3, 2> DcMotor::RampGamma(double t_s, double ramp_s, double series_Ohm) const {
  // z = [x, u, w], ẋ = A·x + B·u, u̇ = w/ramp_s, ẇ = 0: exp(M·t) row block 0, column block w.
  const Params& p = params_;
  Eigen::Matrix<double, 7, 7> m = Eigen::Matrix<double, 7, 7>::Zero();
  const double r = p.resistance_Ohm + series_Ohm;
  m(0, 0) = -r / p.inductance_H;
  m(0, 1) = -p.back_emf_constant_V_s_per_rad / p.inductance_H;
  m(1, 0) = p.torque_constant_Nm_per_A / p.inertia_kg_m2;
  m(1, 1) = -p.viscous_Nm_s_per_rad / p.inertia_kg_m2;
  m(2, 1) = 1.0;
  m(0, 3) = 1.0 / p.inductance_H;
  m(1, 4) = -1.0 / p.inertia_kg_m2;
  m(3, 5) = 1.0 / ramp_s;
  m(4, 6) = 1.0 / ramp_s;
  const Eigen::Matrix<double, 7, 7> e = (m * t_s).exp();
  return e.block<3, 2>(0, 5);
}

void DcMotor::Step(double dt_s, double source_V, double load_Nm, double series_Ohm) {
  StepWith(Lookup(dt_s, series_Ohm), source_V, load_Nm);
}

double DcMotor::VoltageToReachCurrent(double dt_s, double target_current_A, double load_Nm) {
  return VoltageToReachCurrentWith(Lookup(dt_s, 0.0), target_current_A, load_Nm);
}

void DcMotor::StepLocked(double dt_s, double source_V, double series_Ohm) {
  StepLockedWith(Lookup(dt_s, series_Ohm), source_V);
}

}  // namespace tvs::sim
