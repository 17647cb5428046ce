#include "sim/plant_params.h"

#include <algorithm>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

// toml++ header-only with exceptions off in this file only: parse errors come back as
// toml::parse_result, so no exception can escape the loader. (The packaged shared library is
// built with exceptions; its ABI namespace differs, so the two do not collide.)
#define TOML_HEADER_ONLY 1
#define TOML_EXCEPTIONS 0
#include <toml++/toml.h>

namespace tvs::sim {
namespace {

using Code = PlantParamsError::Code;

Unexpected<PlantParamsError> Error(Code code, std::string key, std::string message) {
  return Unexpected(PlantParamsError{code, std::move(key), std::move(message)});
}

enum class Kind : uint8_t { kDouble, kInt, kUint64, kBool };

struct Field {
  const char* table;
  const char* key;
  Kind kind;
  void* target;
};

// The one list of TOML keys: table, key (= the C++ member name), type, destination.
std::vector<Field> Fields(PlantParams& p) {
  return {
      {"motor", "resistance_Ohm", Kind::kDouble, &p.motor.resistance_Ohm},
      {"motor", "inductance_H", Kind::kDouble, &p.motor.inductance_H},
      {"motor", "torque_constant_Nm_per_A", Kind::kDouble, &p.motor.torque_constant_Nm_per_A},
      {"motor",
       "back_emf_constant_V_s_per_rad",
       Kind::kDouble,
       &p.motor.back_emf_constant_V_s_per_rad},
      {"motor", "inertia_kg_m2", Kind::kDouble, &p.motor.inertia_kg_m2},
      {"motor", "viscous_Nm_s_per_rad", Kind::kDouble, &p.motor.viscous_Nm_s_per_rad},
      {"bridge", "supply_V", Kind::kDouble, &p.bridge.supply_V},
      {"bridge", "drop_offset_V", Kind::kDouble, &p.bridge.drop_offset_V},
      {"bridge", "drop_slope_Ohm", Kind::kDouble, &p.bridge.drop_slope_Ohm},
      {"bridge", "diode_forward_V", Kind::kDouble, &p.bridge.diode_forward_V},
      {"bridge", "pwm_levels", Kind::kInt, &p.bridge.pwm_levels},
      {"friction", "coulomb_Nm", Kind::kDouble, &p.friction.coulomb_Nm},
      {"friction", "static_Nm", Kind::kDouble, &p.friction.static_Nm},
      {"friction", "stribeck_speed_rad_per_s", Kind::kDouble, &p.friction.stribeck_speed_rad_per_s},
      {"friction", "stribeck_exponent", Kind::kDouble, &p.friction.stribeck_exponent},
      {"friction", "stick_band_rad_per_s", Kind::kDouble, &p.friction.stick_band_rad_per_s},
      {"encoder", "lines_per_rev", Kind::kInt, &p.encoder.lines_per_rev},
      {"encoder", "index_count", Kind::kInt, &p.encoder.index_count},
      {"encoder", "noise_std_counts", Kind::kDouble, &p.encoder.noise_std_counts},
      {"encoder", "noise_seed", Kind::kUint64, &p.encoder.noise_seed},
      {"simulation", "substeps_per_sample", Kind::kInt, &p.substeps_per_sample},
      {"simulation", "friction_spread", Kind::kDouble, &p.friction_spread},
      {"simulation", "friction_seed", Kind::kUint64, &p.friction_seed},
      {"simulation", "whole_sample_fast_path", Kind::kBool, &p.whole_sample_fast_path},
  };
}

const char* TypeName(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    default:
      return "a date/time";
  }
}

Result<void, PlantParamsError> Assign(const Field& field,
                                      const toml::node& node,
                                      const std::string& dotted,
                                      std::string_view source) {
  const auto wrong = [&](const char* wanted) {
    std::ostringstream m;
    m << source << ": key '" << dotted << "' must be " << wanted << ", got " << TypeName(node);
    return Error(Code::kWrongType, dotted, m.str());
  };
  switch (field.kind) {
    case Kind::kDouble:
      if (const auto* f = node.as_floating_point()) {
        *static_cast<double*>(field.target) = f->get();
      } else if (const auto* i = node.as_integer()) {
        *static_cast<double*>(field.target) = static_cast<double>(i->get());
      } else {
        return wrong("a number");
      }
      return {};
    case Kind::kInt: {
      const auto* i = node.as_integer();
      if (i == nullptr) {
        return wrong("an integer");
      }
      if (i->get() < INT32_MIN || i->get() > INT32_MAX) {
        return Error(Code::kOutOfRange,
                     dotted,
                     std::string(source) + ": key '" + dotted + "' does not fit in 32 bits");
      }
      *static_cast<int*>(field.target) = static_cast<int>(i->get());
      return {};
    }
    case Kind::kBool: {
      const auto* b = node.as_boolean();
      if (b == nullptr) {
        return wrong("a boolean");
      }
      *static_cast<bool*>(field.target) = b->get();
      return {};
    }
    case Kind::kUint64: {
      const auto* i = node.as_integer();
      if (i == nullptr) {
        return wrong("an integer");
      }
      if (i->get() < 0) {
        return Error(Code::kOutOfRange,
                     dotted,
                     std::string(source) + ": key '" + dotted + "' must not be negative");
      }
      *static_cast<uint64_t*>(field.target) = static_cast<uint64_t>(i->get());
      return {};
    }
  }
  return {};
}

Result<void, PlantParamsError> Check(bool ok, const char* key, const char* rule) {
  if (ok) {
    return {};
  }
  return Error(Code::kOutOfRange, key, std::string("key '") + key + "' " + rule);
}

}  // namespace

Result<void, PlantParamsError> ValidatePlantParams(const PlantParams& p) {
  GW_TRY(Check(p.motor.resistance_Ohm > 0, "motor.resistance_Ohm", "must be > 0"));
  GW_TRY(Check(p.motor.inductance_H > 0, "motor.inductance_H", "must be > 0"));
  GW_TRY(
      Check(p.motor.torque_constant_Nm_per_A > 0, "motor.torque_constant_Nm_per_A", "must be > 0"));
  GW_TRY(Check(p.motor.back_emf_constant_V_s_per_rad > 0,
               "motor.back_emf_constant_V_s_per_rad",
               "must be > 0"));
  GW_TRY(Check(p.motor.inertia_kg_m2 > 0, "motor.inertia_kg_m2", "must be > 0"));
  GW_TRY(Check(p.motor.viscous_Nm_s_per_rad >= 0, "motor.viscous_Nm_s_per_rad", "must be >= 0"));
  GW_TRY(Check(p.bridge.supply_V > 0, "bridge.supply_V", "must be > 0"));
  GW_TRY(Check(p.bridge.drop_offset_V >= 0 && p.bridge.drop_offset_V < p.bridge.supply_V,
               "bridge.drop_offset_V",
               "must be >= 0 and below bridge.supply_V"));
  GW_TRY(Check(p.bridge.drop_slope_Ohm >= 0, "bridge.drop_slope_Ohm", "must be >= 0"));
  GW_TRY(Check(p.bridge.diode_forward_V >= 0, "bridge.diode_forward_V", "must be >= 0"));
  GW_TRY(Check(p.bridge.pwm_levels >= 1 && p.bridge.pwm_levels <= 255,
               "bridge.pwm_levels",
               "must be 1..255"));
  GW_TRY(Check(p.friction.coulomb_Nm >= 0, "friction.coulomb_Nm", "must be >= 0"));
  GW_TRY(Check(p.friction.static_Nm >= p.friction.coulomb_Nm,
               "friction.static_Nm",
               "must be >= friction.coulomb_Nm"));
  GW_TRY(Check(
      p.friction.stribeck_speed_rad_per_s > 0, "friction.stribeck_speed_rad_per_s", "must be > 0"));
  GW_TRY(Check(p.friction.stribeck_exponent > 0, "friction.stribeck_exponent", "must be > 0"));
  GW_TRY(
      Check(p.friction.stick_band_rad_per_s >= 0, "friction.stick_band_rad_per_s", "must be >= 0"));
  GW_TRY(Check(p.encoder.lines_per_rev >= 1 && p.encoder.lines_per_rev <= (1 << 20),
               "encoder.lines_per_rev",
               "must be 1..1048576"));
  GW_TRY(Check(p.encoder.index_count >= 0 && p.encoder.index_count < 4 * p.encoder.lines_per_rev,
               "encoder.index_count",
               "must be 0..4*lines_per_rev-1"));
  GW_TRY(Check(p.encoder.noise_std_counts >= 0, "encoder.noise_std_counts", "must be >= 0"));
  GW_TRY(Check(p.substeps_per_sample >= 1 && p.substeps_per_sample <= 4096,
               "simulation.substeps_per_sample",
               "must be 1..4096"));
  GW_TRY(Check(p.friction_spread >= 0 && p.friction_spread < 1,
               "simulation.friction_spread",
               "must be in [0, 1)"));
  return {};
}

Result<PlantParams, PlantParamsError> ParsePlantParams(std::string_view toml_text,
                                                       std::string_view source_name) {
  toml::parse_result parsed = toml::parse(toml_text, source_name);
  if (!parsed) {
    const toml::parse_error& e = parsed.error();
    std::ostringstream m;
    m << source_name << ":" << e.source().begin.line << ":" << e.source().begin.column << ": "
      << e.description();
    return Error(Code::kSyntax, "", m.str());
  }
  PlantParams params;
  const std::vector<Field> fields = Fields(params);
  for (auto&& [table_key, table_node] : parsed.table()) {
    const std::string table_name(table_key.str());
    const bool known_table = std::any_of(
        fields.begin(), fields.end(), [&](const Field& f) { return table_name == f.table; });
    if (!known_table) {
      return Error(Code::kUnknownKey,
                   table_name,
                   std::string(source_name) + ": unknown key '" + table_name + "'");
    }
    const toml::table* table = table_node.as_table();
    if (table == nullptr) {
      return Error(Code::kWrongType,
                   table_name,
                   std::string(source_name) + ": key '" + table_name + "' must be a table, got " +
                       TypeName(table_node));
    }
    for (auto&& [key, node] : *table) {
      const std::string dotted = table_name + "." + std::string(key.str());
      const auto field = std::find_if(fields.begin(), fields.end(), [&](const Field& f) {
        return table_name == f.table && key.str() == f.key;
      });
      if (field == fields.end()) {
        return Error(
            Code::kUnknownKey, dotted, std::string(source_name) + ": unknown key '" + dotted + "'");
      }
      GW_TRY(Assign(*field, node, dotted, source_name));
    }
  }
  if (auto valid = ValidatePlantParams(params); !valid) {
    PlantParamsError e = valid.error();
    e.message = std::string(source_name) + ": " + e.message;
    return Unexpected(std::move(e));
  }
  return params;
}

Result<PlantParams, PlantParamsError> LoadPlantParams(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return Error(Code::kCannotOpen, "", path + ": cannot open");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) {
    return Error(Code::kCannotOpen, "", path + ": read error");
  }
  return ParsePlantParams(text.str(), path);
}

FrictionSpreadFactors DrawFrictionSpread(double spread, uint64_t seed) {
  if (spread == 0.0) {
    return {};
  }
  std::mt19937_64 rng(seed);
  const auto factor = [&] {
    const double u01 = static_cast<double>(rng() >> 11) * 0x1.0p-53;  // [0, 1)
    return 1.0 + spread * (2.0 * u01 - 1.0);
  };
  FrictionSpreadFactors f;
  f.coulomb = factor();
  f.static_friction = factor();
  f.viscous = factor();
  return f;
}

PlantParams ApplyFrictionSpread(const PlantParams& params) {
  PlantParams out = params;
  const FrictionSpreadFactors f = DrawFrictionSpread(params.friction_spread, params.friction_seed);
  out.friction.coulomb_Nm *= f.coulomb;
  out.friction.static_Nm =
      std::max(out.friction.static_Nm * f.static_friction, out.friction.coulomb_Nm);
  out.motor.viscous_Nm_s_per_rad *= f.viscous;
  out.friction_spread = 0.0;
  return out;
}

}  // namespace tvs::sim
