#include "sim/friction.h"

#include "protocol/result.h"

namespace tvs::sim {

Friction::Friction() : Friction(Params{}) {}

Friction::Friction(const Params& params) : params_(params) {
  GW_CHECK(params_.coulomb_Nm >= 0.0);
  GW_CHECK(params_.static_Nm >= params_.coulomb_Nm);
  GW_CHECK(params_.stribeck_speed_rad_per_s > 0.0);
  GW_CHECK(params_.stick_band_rad_per_s >= 0.0);
}

}  // namespace tvs::sim
