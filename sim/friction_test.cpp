#include "sim/friction.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tvs::sim {
namespace {

TEST(Friction, SlipTorque_FastIsCoulombAndOpposesMotion) {
  const Friction friction;
  EXPECT_NEAR(friction.SlipTorque(100.0), 2.0e-4, 1e-15);
  EXPECT_NEAR(friction.SlipTorque(-100.0), -2.0e-4, 1e-15);
}

TEST(Friction, SlipTorque_AtStribeckSpeed_IsCoulombPlusExcessOverE) {
  const Friction friction;
  EXPECT_NEAR(friction.SlipTorque(0.2), 2.0e-4 + 1.0e-4 / std::exp(1.0), 1e-15);
  EXPECT_NEAR(friction.SlipTorque(-0.2), -(2.0e-4 + 1.0e-4 / std::exp(1.0)), 1e-15);
}

TEST(Friction, SlipTorque_TustinExponent) {
  Friction::Params p;
  p.stribeck_exponent = 1.0;
  const Friction friction(p);
  EXPECT_NEAR(friction.SlipTorque(0.4), 2.0e-4 + 1.0e-4 * std::exp(-2.0), 1e-15);
}

TEST(Friction, Evaluate_AtRestBelowStatic_SticksAndBalancesDrive) {
  const Friction friction;
  const Friction::Decision d = friction.Evaluate(0.0, 2.9e-4);
  EXPECT_TRUE(d.stuck);
  EXPECT_EQ(d.torque_Nm, 2.9e-4);
  EXPECT_TRUE(friction.Evaluate(0.019, -3.0e-4).stuck);  // inside the band, at T_S
}

TEST(Friction, Evaluate_AtRestAboveStatic_BreaksAwayAgainstDrive) {
  const Friction friction;
  Friction::Decision d = friction.Evaluate(0.0, 3.01e-4);
  EXPECT_FALSE(d.stuck);
  EXPECT_EQ(d.torque_Nm, 3.0e-4);
  d = friction.Evaluate(0.0, -1e-3);
  EXPECT_FALSE(d.stuck);
  EXPECT_EQ(d.torque_Nm, -3.0e-4);
}

TEST(Friction, Evaluate_OutsideBand_SlipsWithStribeckMapWhateverTheDrive) {
  const Friction friction;
  const Friction::Decision d = friction.Evaluate(-5.0, 0.0);
  EXPECT_FALSE(d.stuck);
  EXPECT_EQ(d.torque_Nm, friction.SlipTorque(-5.0));
}

}  // namespace
}  // namespace tvs::sim
