#include "sim/friction.h"

#include <cmath>

#include "protocol/result.h"

namespace tvs::sim {

Friction::Friction() : Friction(Params{}) {}

Friction::Friction(const Params& params) : params_(params) {
  GW_CHECK(params_.coulomb_Nm >= 0.0);
  GW_CHECK(params_.static_Nm >= params_.coulomb_Nm);
  GW_CHECK(params_.stribeck_speed_rad_per_s > 0.0);
  GW_CHECK(params_.stick_band_rad_per_s >= 0.0);
}

double Friction::SlipTorque(double speed_rad_per_s) const {
  if (speed_rad_per_s == 0.0) {
    return 0.0;
  }
  const Params& p = params_;
  const double x = std::abs(speed_rad_per_s) / p.stribeck_speed_rad_per_s;
  const double shape = p.stribeck_exponent == 2.0 ? x * x : std::pow(x, p.stribeck_exponent);
  // Past shape 36 the Stribeck excess is below 2e−16 of itself: skip the exp (hot path).
  const double magnitude =
      shape > 36.0 ? p.coulomb_Nm : p.coulomb_Nm + (p.static_Nm - p.coulomb_Nm) * std::exp(-shape);
  return speed_rad_per_s > 0.0 ? magnitude : -magnitude;
}

Friction::Decision Friction::Evaluate(double speed_rad_per_s, double drive_Nm) const {
  const Params& p = params_;
  if (std::abs(speed_rad_per_s) < p.stick_band_rad_per_s) {
    if (std::abs(drive_Nm) <= p.static_Nm) {
      return {true, drive_Nm};
    }
    return {false, drive_Nm > 0.0 ? p.static_Nm : -p.static_Nm};
  }
  return {false, SlipTorque(speed_rad_per_s)};
}

}  // namespace tvs::sim
