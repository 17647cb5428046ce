#include "sim/h_bridge.h"

#include <algorithm>

#include "protocol/result.h"

namespace tvs::sim {

HBridge::HBridge() : HBridge(Params{}) {}

HBridge::HBridge(const Params& params) : params_(params) {
  GW_CHECK(params_.pwm_levels > 0);
  for (int m = 0; m < 256; ++m) {
    const int level = std::min<int>(m, params_.pwm_levels);
    duty_[m] = static_cast<double>(level) / params_.pwm_levels;
  }
}

}  // namespace tvs::sim
