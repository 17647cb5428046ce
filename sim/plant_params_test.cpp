#include "sim/plant_params.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "protocol/result_matchers.h"

namespace tvs::sim {
namespace {

using ::testing::HasSubstr;
using ::tvs::testing::IsOk;
using Code = PlantParamsError::Code;

TEST(PlantParams, DefaultFile_LoadsExactlyTheDefaults) {
  const auto loaded = LoadPlantParams(GW_SIM_DEFAULT_PARAMS_TOML);
  ASSERT_THAT(loaded, IsOk()) << loaded.error().message;
  EXPECT_TRUE(loaded.value() == PlantParams{});
  EXPECT_EQ(loaded->motor.resistance_Ohm, 7.39);
  EXPECT_EQ(loaded->encoder.lines_per_rev, 1024);
}

TEST(PlantParams, Defaults_AreValid) { EXPECT_THAT(ValidatePlantParams(PlantParams{}), IsOk()); }

TEST(PlantParams, EmptyText_GivesDefaults) {
  const auto parsed = ParsePlantParams("");
  ASSERT_THAT(parsed, IsOk());
  EXPECT_TRUE(parsed.value() == PlantParams{});
}

TEST(PlantParams, PartialText_OverridesOnlyGivenKeys_IntegerAcceptedForFloat) {
  const auto parsed = ParsePlantParams("[bridge]\nsupply_V = 24\n[encoder]\nlines_per_rev = 500\n");
  ASSERT_THAT(parsed, IsOk());
  PlantParams expected;
  expected.bridge.supply_V = 24.0;
  expected.encoder.lines_per_rev = 500;
  EXPECT_TRUE(parsed.value() == expected);
}

TEST(PlantParams, UnknownKey_IsErrorNamingIt) {
  const auto parsed = ParsePlantParams("[motor]\nresistence_Ohm = 7.0\n", "axis.toml");
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().code, Code::kUnknownKey);
  EXPECT_EQ(parsed.error().key, "motor.resistence_Ohm");
  EXPECT_EQ(parsed.error().message, "axis.toml: unknown key 'motor.resistence_Ohm'");
}

TEST(PlantParams, UnknownTable_IsErrorNamingIt) {
  const auto parsed = ParsePlantParams("[gearbox]\nratio = 35\n");
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().code, Code::kUnknownKey);
  EXPECT_EQ(parsed.error().key, "gearbox");
}

TEST(PlantParams, WrongType_IsErrorNamingKeyAndTypes) {
  const auto parsed = ParsePlantParams("[motor]\ninductance_H = \"0.7 mH\"\n", "axis.toml");
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().code, Code::kWrongType);
  EXPECT_EQ(parsed.error().key, "motor.inductance_H");
  EXPECT_EQ(parsed.error().message,
            "axis.toml: key 'motor.inductance_H' must be a number, got a string");
}

TEST(PlantParams, FloatForIntegerField_IsWrongType) {
  const auto parsed = ParsePlantParams("[simulation]\nsubsteps_per_sample = 8.0\n");
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().code, Code::kWrongType);
  EXPECT_EQ(parsed.error().key, "simulation.substeps_per_sample");
}

TEST(PlantParams, KeyAtTopLevelNotTable_IsWrongType) {
  const auto parsed = ParsePlantParams("motor = 3\n");
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().code, Code::kWrongType);
  EXPECT_EQ(parsed.error().key, "motor");
}

TEST(PlantParams, OutOfRange_IsErrorNamingKey) {
  auto parsed = ParsePlantParams("[motor]\nresistance_Ohm = -1.0\n");
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().code, Code::kOutOfRange);
  EXPECT_EQ(parsed.error().key, "motor.resistance_Ohm");
  parsed = ParsePlantParams("[friction]\nstatic_Nm = 1e-4\n");  // below Coulomb 2e-4
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().key, "friction.static_Nm");
  parsed = ParsePlantParams("[encoder]\nnoise_seed = -3\n");
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().code, Code::kOutOfRange);
  EXPECT_EQ(parsed.error().key, "encoder.noise_seed");
}

TEST(PlantParams, SyntaxError_ReportsLine) {
  const auto parsed = ParsePlantParams("[motor]\nresistance_Ohm = = 3\n", "axis.toml");
  ASSERT_FALSE(parsed.has_value());
  EXPECT_EQ(parsed.error().code, Code::kSyntax);
  EXPECT_THAT(parsed.error().message, HasSubstr("axis.toml:2:"));
}

TEST(PlantParams, MissingFile_IsCannotOpen) {
  const auto loaded = LoadPlantParams("/nonexistent/dcx22l.toml");
  ASSERT_FALSE(loaded.has_value());
  EXPECT_EQ(loaded.error().code, Code::kCannotOpen);
  EXPECT_EQ(loaded.error().message, "/nonexistent/dcx22l.toml: cannot open");
}

TEST(PlantParams, FrictionSpread_ZeroSpread_KeepsNominalExactly) {
  PlantParams p;
  p.friction_seed = 99;
  EXPECT_TRUE(ApplyFrictionSpread(p) == p);
}

TEST(PlantParams, FrictionSpread_SameSeedReproducible_DifferentSeedDiffers) {
  PlantParams p;
  p.friction_spread = 0.3;
  p.friction_seed = 7;
  const PlantParams a = ApplyFrictionSpread(p);
  const PlantParams b = ApplyFrictionSpread(p);
  EXPECT_TRUE(a == b);
  EXPECT_EQ(a.friction_spread, 0.0);
  p.friction_seed = 8;
  const PlantParams c = ApplyFrictionSpread(p);
  EXPECT_NE(a.friction.coulomb_Nm, c.friction.coulomb_Nm);
  for (const PlantParams* q : {&a, &c}) {
    EXPECT_GE(q->friction.coulomb_Nm, 0.7 * 2.0e-4);
    EXPECT_LT(q->friction.coulomb_Nm, 1.3 * 2.0e-4);
    EXPECT_GE(q->friction.static_Nm, q->friction.coulomb_Nm);
    EXPECT_NE(q->motor.viscous_Nm_s_per_rad, 5.0e-7);
  }
}

TEST(PlantParams, FrictionSpread_FactorsAreFixedBySeed) {
  // Pinned: the raw mt19937_64 sequence is fixed by the C++ standard, so this holds on every
  // conforming library; if it changes, every seeded experiment changes with it.
  const FrictionSpreadFactors f = DrawFrictionSpread(0.5, 1);
  EXPECT_DOUBLE_EQ(f.coulomb, 0.63387664401253263);
  EXPECT_NE(f.static_friction, f.coulomb);
  EXPECT_NE(f.viscous, f.static_friction);
}

}  // namespace
}  // namespace tvs::sim
