// No mode (0), docs/cia402.md "No mode (0)": ros2_canopen sends 0x6060 = 0 from activation
// until its first mode switch and enables the drive in it. The servo holds the position it
// was enabled at (the drive's enable batch), set-points do nothing, bits 10/12/13 are 0, and
// halt stops nothing (the drive only remembers it for the next mode).
#include <memory>

#include "gateway/drive/mode.h"

namespace tvs::gateway {
namespace {

class NoMode final : public DriveMode {
 public:
  void OnControlword(uint16_t, uint16_t) override {}
  void Reset() override {}
  ModeBits Status(bool) const override { return {}; }
  bool HaltStops() const override { return false; }
};

}  // namespace

std::unique_ptr<DriveMode> MakeNoMode(ModeContext&) { return std::make_unique<NoMode>(); }

}  // namespace tvs::gateway
