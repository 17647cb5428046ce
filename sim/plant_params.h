// Every parameter of the simulated axis in one struct, with the maxon DCX 22 L "Set A" axis of
// docs/simulator.md "Parameters" as default, and its loader from TOML (sim/dcx22l.toml holds the
// defaults).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "protocol/result.h"
#include "sim/dc_motor.h"
#include "sim/encoder.h"
#include "sim/friction.h"
#include "sim/h_bridge.h"

namespace tvs::sim {

struct PlantParams {
  DcMotor::Params motor;      // TOML table [motor]
  HBridge::Params bridge;     // [bridge]
  Friction::Params friction;  // [friction]
  Encoder::Params encoder;    // [encoder]

  // [simulation]
  // Sub-steps per Plant::Step. 8 makes one sub-step = one PWM period (32 µs at the assumed
  // 31.25 kHz, UNCERTAIN) for the 256 µs LM629 sample: the averaged bridge is defined per
  // PWM period, and 32 µs is a third of τe ≈ 0.1 ms, so the current-dependent bridge drop and
  // the friction decision, held over a sub-step, follow the current (the ZOH itself is exact
  // for any step). Checked by Plant.SubstepInvariance_* tests.
  int substeps_per_sample = 8;
  // Per-run friction variation: T_C, T_S and b are each scaled by (1 + spread·u), u uniform in
  // [−1, 1) drawn from mt19937_64(friction_seed). 0 = the nominal values exactly.
  double friction_spread = 0.0;
  uint64_t friction_seed = 0;
  // Take a whole sample as one exact ZOH step where the model is linear over it, and the
  // (inexact, tolerance in docs/simulator.md) slow-slip path while the shaft slips slowly (see
  // Plant::Step). Off = always the pure sub-stepped reference (a test checks they agree).
  bool whole_sample_fast_path = true;

  friend bool operator==(const PlantParams&, const PlantParams&) = default;
};

/// Why a parameter set was rejected. `key` is the dotted TOML key ("motor.resistance_Ohm"),
/// empty for a file or syntax error; `message` is one line for a human, naming key and file.
struct PlantParamsError {
  enum class Code : uint8_t {
    kCannotOpen,  // the file could not be read
    kSyntax,      // not valid TOML
    kUnknownKey,  // a table or key this struct does not have (a typo would otherwise be lost)
    kWrongType,   // e.g. a string where a number belongs, a float for an integer field
    kOutOfRange,  // e.g. a negative resistance, static friction below Coulomb friction
  };
  Code code = Code::kSyntax;
  std::string key;
  std::string message;
};

/// Checks physical sanity, so that the components' GW_CHECKs cannot fire on loaded data.
/// Errors: kOutOfRange naming the first offending key.
Result<void, PlantParamsError> ValidatePlantParams(const PlantParams& params);

/// Parses TOML text. Keys that are absent keep their defaults; integers are accepted for
/// float fields. `source_name` only labels messages. Never throws.
/// Errors: kSyntax, kUnknownKey, kWrongType, kOutOfRange.
Result<PlantParams, PlantParamsError> ParsePlantParams(std::string_view toml_text,
                                                       std::string_view source_name = "toml");

/// Reads and parses a TOML file. Errors: kCannotOpen, then as ParsePlantParams.
Result<PlantParams, PlantParamsError> LoadPlantParams(const std::string& path);

/// Scale factors (1 + spread·u), u uniform in [−1, 1), for T_C, T_S and b, drawn in that order
/// from mt19937_64(seed). The raw engine output is mapped to u by hand, because the engine's
/// sequence is fixed by the standard and std::uniform_real_distribution's is not.
struct FrictionSpreadFactors {
  double coulomb = 1.0;
  double static_friction = 1.0;
  double viscous = 1.0;
};
FrictionSpreadFactors DrawFrictionSpread(double spread, uint64_t seed);

/// `params` with the friction spread applied (friction.coulomb_Nm, friction.static_Nm,
/// motor.viscous_Nm_s_per_rad scaled), spread reset to 0. Static friction is kept ≥ Coulomb.
PlantParams ApplyFrictionSpread(const PlantParams& params);

}  // namespace tvs::sim
