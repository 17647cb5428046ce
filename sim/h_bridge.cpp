#include "sim/h_bridge.h"

#include <algorithm>

#include "protocol/result.h"

namespace tvs::sim {

HBridge::HBridge() : HBridge(Params{}) {}

HBridge::HBridge(const Params& params) : params_(params) { GW_CHECK(params_.pwm_levels > 0); }

double HBridge::Duty(const PwmInput& pwm) const {
  if (pwm.motor_off) {
    return 0.0;
  }
  const int level = std::min<int>(pwm.magnitude, params_.pwm_levels);
  return static_cast<double>(level) / params_.pwm_levels;
}

HBridge::Output HBridge::Drive(const PwmInput& pwm, double current_A, double back_emf_V) const {
  const Params& p = params_;
  const double diode_V = p.supply_V + 2.0 * p.diode_forward_V;
  if (pwm.motor_off) {
    if (current_A > 0.0) {
      return {-diode_V, 0.0, Conduction::kDiodeDecay};
    }
    if (current_A < 0.0) {
      return {diode_V, 0.0, Conduction::kDiodeDecay};
    }
    return {back_emf_V, 0.0, Conduction::kOpen};
  }
  const double s = pwm.negative ? -1.0 : 1.0;
  const double duty = Duty(pwm);
  if (duty == 0.0) {
    // No on-time: the sink pair shorts the motor for the whole period, whatever the sign pin
    // and the current's direction, so −Rb·i is exact (no held source).
    return {0.0, p.drop_slope_Ohm, Conduction::kDriven};
  }
  if (s * current_A >= 0.0) {
    return {duty * s * (p.supply_V - p.drop_offset_V), p.drop_slope_Ohm, Conduction::kDriven};
  }
  return {
      duty * s * diode_V - (1.0 - duty) * p.drop_slope_Ohm * current_A, 0.0, Conduction::kDriven};
}

}  // namespace tvs::sim
