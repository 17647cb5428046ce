#include "sim/dc_motor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace tvs::sim {
namespace {

constexpr double kSample_s = 256e-6;  // LM629 sample at 8 MHz (LM629 datasheet Table 1)

// Analytic response of the 2-state (i, ω) part to a voltage step V from rest, with the shaft
// free and no load: ω(t) = K·[1/(λ1λ2) + e^(λ1 t)/(λ1(λ1−λ2)) + e^(λ2 t)/(λ2(λ2−λ1))],
// K = kt·V/(L·J), λ the roots of s² + (R/L + b/J)·s + (R·b + kt·ke)/(L·J).
struct Analytic {
  double l1, l2, k;
  explicit Analytic(const DcMotor::Params& p, double v) {
    const double a1 = p.resistance_Ohm / p.inductance_H + p.viscous_Nm_s_per_rad / p.inertia_kg_m2;
    const double a0 = (p.resistance_Ohm * p.viscous_Nm_s_per_rad +
                       p.torque_constant_Nm_per_A * p.back_emf_constant_V_s_per_rad) /
                      (p.inductance_H * p.inertia_kg_m2);
    const double disc = std::sqrt(a1 * a1 - 4 * a0);
    l1 = (-a1 + disc) / 2;
    l2 = (-a1 - disc) / 2;
    k = p.torque_constant_Nm_per_A * v / (p.inductance_H * p.inertia_kg_m2);
  }
  double Speed(double t) const {
    return k * (1 / (l1 * l2) + std::exp(l1 * t) / (l1 * (l1 - l2)) +
                std::exp(l2 * t) / (l2 * (l2 - l1)));
  }
  double Angle(double t) const {
    return k * (t / (l1 * l2) + (std::exp(l1 * t) - 1) / (l1 * l1 * (l1 - l2)) +
                (std::exp(l2 * t) - 1) / (l2 * l2 * (l2 - l1)));
  }
};

TEST(DcMotor, DefaultParams_AreDcx22lSetAWithMirror) {
  const DcMotor::Params p;
  EXPECT_EQ(p.resistance_Ohm, 7.39);
  EXPECT_EQ(p.inductance_H, 7.46e-4);
  EXPECT_EQ(p.torque_constant_Nm_per_A, 0.0452);
  EXPECT_NEAR(p.back_emf_constant_V_s_per_rad, 60.0 / (2 * std::numbers::pi * 211.0), 1e-6);
  EXPECT_EQ(p.inertia_kg_m2, 1.085e-6);
  // Datasheet time constants: τe = L/R = 0.101 ms, τm(rotor only) = R·J/kt² = 3.2 ms [S3].
  EXPECT_NEAR(p.inductance_H / p.resistance_Ohm, 0.101e-3, 0.001e-3);
  EXPECT_NEAR(p.resistance_Ohm * 8.85e-7 / (p.torque_constant_Nm_per_A * 0.0452), 3.2e-3, 0.02e-3);
}

TEST(DcMotor, LockedRotor_VoltageStep_CurrentIsFirstOrderExponential) {
  DcMotor motor;
  const double v = 10.0;
  const double r = motor.params().resistance_Ohm;
  const double tau = motor.params().inductance_H / r;
  for (int k = 1; k <= 40; ++k) {
    motor.StepLocked(kSample_s / 8, v);
    const double t = k * kSample_s / 8;
    EXPECT_NEAR(motor.state().current_A(), v / r * (1 - std::exp(-t / tau)), 1e-12) << k;
  }
  EXPECT_EQ(motor.state().speed_rad_per_s(), 0.0);
  EXPECT_EQ(motor.state().angle_rad(), 0.0);
}

TEST(DcMotor, HugeInertia_VoltageStep_MatchesLockedRotorCurrent) {
  DcMotor::Params p;
  p.inertia_kg_m2 = 1e3;  // shaft effectively held
  DcMotor motor(p);
  const double tau = p.inductance_H / p.resistance_Ohm;
  motor.Step(kSample_s, 10.0, 0.0);
  EXPECT_NEAR(
      motor.state().current_A(), 10.0 / p.resistance_Ohm * (1 - std::exp(-kSample_s / tau)), 1e-9);
}

TEST(DcMotor, FreeShaft_VoltageStep_MatchesAnalyticSolution) {
  DcMotor motor;
  const Analytic exact(motor.params(), 10.0);
  for (int k = 1; k <= 200; ++k) {  // 51.2 ms ≈ 13 mechanical time constants
    motor.Step(kSample_s, 10.0, 0.0);
    const double t = k * kSample_s;
    ASSERT_NEAR(motor.state().speed_rad_per_s(), exact.Speed(t), 1e-9 * 230) << k;
    ASSERT_NEAR(motor.state().angle_rad(), exact.Angle(t), 1e-11 * 230) << k;
  }
}

TEST(DcMotor, FreeShaft_Eigenvalues_MatchPlantNote) {
  // docs/simulator.md "Numerical checks": Set A, J = 10.85 g·cm², poles −9643 and −263 s⁻¹.
  const Analytic exact(DcMotor::Params{}, 1.0);
  EXPECT_NEAR(exact.l2, -9643, 10);
  EXPECT_NEAR(exact.l1, -263, 1);
}

TEST(DcMotor, FreeShaft_MechanicalTimeConstant_SpeedReaches63PercentAtTau) {
  DcMotor motor;
  const double v = 10.0;
  const Analytic exact(motor.params(), v);
  const double tau_m = -1.0 / exact.l1;  // 3.8 ms with the mirror
  const double final_speed = exact.Speed(1.0);
  const int steps = static_cast<int>(std::lround(tau_m / 1e-5));
  for (int k = 0; k < steps; ++k) {
    motor.Step(1e-5, v, 0.0);
  }
  // The fast electrical pole delays the response by ≈ τe, so slightly under 1 − 1/e.
  EXPECT_NEAR(motor.state().speed_rad_per_s() / final_speed, 1 - std::exp(-1.0), 0.03);
}

TEST(DcMotor, NoLoadSpeed_At48V_MatchesDatasheet10100rpm) {
  DcMotor motor;
  // Datasheet no-load current 16.2 mA [S2] ↔ the loss torque kt·I0 at 10,100 rpm; here the
  // viscous term b·ω plus 0.2 mNm Coulomb (sim::Friction default) as a constant load.
  for (int k = 0; k < 400; ++k) {  // 102 ms ≫ τm
    motor.Step(kSample_s, 48.0, 2.0e-4);
  }
  const double rpm = motor.state().speed_rad_per_s() * 60 / (2 * std::numbers::pi);
  EXPECT_NEAR(rpm, 10100, 0.01 * 10100);
  EXPECT_NEAR(motor.state().current_A(), 0.0162, 0.002);  // I0 16.2 mA [S2]
}

TEST(DcMotor, Stall_At48V_CurrentAndTorqueMatchDatasheet) {
  DcMotor motor;
  for (int k = 0; k < 40; ++k) {  // 10 ms ≫ τe
    motor.StepLocked(kSample_s, 48.0);
  }
  EXPECT_NEAR(motor.state().current_A(), 48.0 / 7.39, 1e-9);
  EXPECT_NEAR(motor.torque_Nm(), 0.294, 0.01 * 0.294);  // stall torque 294 mNm [S2, S3]
}

TEST(DcMotor, SubStepping_OneVersusEightSteps_AgreeToRoundOff) {
  DcMotor one;
  DcMotor eight;
  for (int k = 0; k < 40; ++k) {
    const double v = k < 20 ? 10.0 : -10.0;  // a full-voltage reversal test
    one.Step(kSample_s, v, 1e-4);
    for (int j = 0; j < 8; ++j) {
      eight.Step(kSample_s / 8, v, 1e-4);
    }
    ASSERT_NEAR(one.state().current_A(), eight.state().current_A(), 1e-12) << k;
    ASSERT_NEAR(one.state().speed_rad_per_s(), eight.state().speed_rad_per_s(), 1e-10) << k;
    ASSERT_NEAR(one.state().angle_rad(), eight.state().angle_rad(), 1e-12) << k;
  }
}

TEST(DcMotor, Discretisation_IsComputedOncePerStepSize) {
  DcMotor motor;
  for (int k = 0; k < 100; ++k) {
    motor.Step(kSample_s, 1.0, 0.0);
    motor.Step(kSample_s / 8, 1.0, 0.0);
    motor.StepLocked(kSample_s, 1.0);
  }
  EXPECT_EQ(motor.discretisation_count(), 2);
}

TEST(DcMotor, EnergyBalance_ElectricalInEqualsLossesPlusStored) {
  DcMotor::Params p;
  p.back_emf_constant_V_s_per_rad = p.torque_constant_Nm_per_A;  // lossless conversion
  DcMotor motor(p);
  const double h = 1e-6;
  const double load = 1e-3;
  double e_in = 0, e_r = 0, e_b = 0, e_load = 0;
  for (int k = 0; k < 20000; ++k) {  // 20 ms
    const double v = k < 10000 ? 10.0 : -5.0;
    const double i0 = motor.state().current_A(), w0 = motor.state().speed_rad_per_s();
    motor.Step(h, v, load);
    const double i1 = motor.state().current_A(), w1 = motor.state().speed_rad_per_s();
    const double i = (i0 + i1) / 2, w = (w0 + w1) / 2;  // trapezoidal quadrature
    e_in += v * i * h;
    e_r += p.resistance_Ohm * (i0 * i0 + i1 * i1) / 2 * h;
    e_b += p.viscous_Nm_s_per_rad * (w0 * w0 + w1 * w1) / 2 * h;
    e_load += load * w * h;
  }
  const double i = motor.state().current_A(), w = motor.state().speed_rad_per_s();
  const double stored = 0.5 * p.inductance_H * i * i + 0.5 * p.inertia_kg_m2 * w * w;
  EXPECT_NEAR(e_in, e_r + e_b + e_load + stored, 1e-4 * e_in);
}

}  // namespace
}  // namespace tvs::sim
