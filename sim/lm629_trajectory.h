// The LM629 trajectory (profile) generator: a pure fixed-point model that steps once per
// sample period (datasheet p10, p19-21).
//
// Units are the chip's own: positions in quadrature counts, velocity in 16.16 counts/sample,
// acceleration in 16.16 counts/sample². The generator keeps the desired position with a
// 16-bit fraction, so a velocity with a fractional part gives the right average speed
// while RDDP reports whole counts (datasheet p10 "position resolution is whole counts").
//
// Double buffering (datasheet p19-21): LTRJ writes into input buffers (Load*), STT
// (Start()) transfers what was loaded since the last STT into the working registers.
// Nothing here reads a clock: the chip calls Step() once per sample.
//
// UNCERTAIN choices (docs/simulator.md, UNCERTAIN points 3 and 4, has the table):
//  * Profile shape: time-optimal in discrete time. Each sample the speed toward the target
//    becomes min(speed + a, vmax, Vstop(r)), where Vstop(r) is the largest speed s from which
//    moving s, s-a, s-2a, ... (never below 0) covers at most the remaining distance r. This
//    never decelerates faster than a, never exceeds vmax, gives a triangle when the move is
//    short, and lands exactly on the target. The sample that lands keeps its speed (<= a);
//    the next sample drops the velocity to 0 and sets "on target" (trajectory complete).
//  * Relative position adds to the last commanded target (as SBPR does); relative velocity
//    and acceleration add (as signed 32-bit values) to the working velocity/acceleration.
//    Results are clamped to 0..3FFFFFFFh.
//  * Each loaded value stays pending until STT; a later LTRJ replaces the control word
//    (mode, direction, stop bits) but keeps values loaded earlier and not yet transferred.
//  * STT with a new acceleration is a command error only while a position-mode move is
//    still running (not on target); in velocity mode acceleration may change on the fly.
//  * a = 0 or vmax = 0 in position mode: the generator cannot move and the move never
//    completes (the real chip would hang the same way; the host must not do this).
#pragma once

#include <algorithm>
#include <cstdint>

namespace tvs::sim {

class Lm629Trajectory {
 public:
  /// Outcome of STT.
  enum class StartResult : uint8_t {
    kStarted,   // buffers transferred; motion (or stop) begins at the next Step()
    kMotorOff,  // control word had bit 8: transferred, generator stopped, chip must turn
                // the motor off
    kRejectedAccelerationChange,  // acceleration loaded during a position-mode move:
                                  // nothing transferred (the chip raises command error)
  };

  /// RESET: working registers and buffers to 0, desired position 0, on target.
  void Reset();

  // --- LTRJ (input buffers) -------------------------------------------------------------
  /// The LTRJ control word (datasheet Table 5). Replaces mode/direction/stop bits; the
  /// load/relative bits of this word decide how the following Load* values are taken.
  void LoadControlWord(uint16_t word);
  /// 16.16 counts/sample²; sets the "acceleration loaded" signal (signals bit 14).
  void LoadAcceleration(uint32_t acceleration);
  /// 16.16 counts/sample (magnitude; velocity-mode direction comes from bit 12).
  void LoadVelocity(uint32_t velocity);
  /// Counts (absolute, or relative to the last commanded target).
  void LoadPosition(int32_t position_counts);

  // --- STT ------------------------------------------------------------------------------
  /// Transfers the pending buffers to the working registers and applies the control word's
  /// mode and stop bits. Clears "on target". See StartResult for the outcomes.
  StartResult Start();

  // --- Per sample -----------------------------------------------------------------------
  /// Advances the profile by one sample period. Allocation-free, O(1). The dispatch and the
  /// velocity-mode step are inline (they run every chip sample); the position-mode step is
  /// not (it is long, and its division dwarfs a call).
  void Step() {
    switch (phase_) {
      case Phase::kOnTarget:
        break;
      case Phase::kPosition:
        StepPosition();
        break;
      case Phase::kVelocity:
        StepVelocity();
        break;
      case Phase::kSmoothStop:
        StepSmoothStop();
        break;
      case Phase::kAbruptStop:
        FinishAt(position_fp_);
        break;
    }
  }

  /// Motor is off (LPES trip, LTRJ bit 8, reset): the desired position follows the real
  /// position so that turning the motor on again (STT) does not jump; the generator is
  /// stopped and on target, with the target at that position.
  void HoldAt(int32_t real_position_counts);

  /// DFH: the coordinate origin moves by `delta_counts` (the old real position becomes 0),
  /// so every stored position (desired, target) is shifted by -delta_counts and the
  /// motion continues to the same physical point.
  void ShiftOrigin(int32_t delta_counts);

  // --- Read-back ------------------------------------------------------------------------
  /// RDDP: integer part (floor) of the desired position, wrapped to 32 bits.
  int32_t desired_position() const { return WrapToInt32(position_fp_ >> 16); }
  /// RDDV: signed 16.16 counts/sample.
  int32_t desired_velocity() const { return static_cast<int32_t>(velocity_fp_); }
  /// Desired position with its 16-bit fraction (counts << 16).
  int64_t desired_position_fp() const { return position_fp_; }
  /// Integer part of the working target (SBPR adds to this).
  int32_t target_position() const { return WrapToInt32(target_fp_ >> 16); }
  /// Signals bit 10: the generator finished the last STT's trajectory.
  bool on_target() const { return phase_ == Phase::kOnTarget; }
  /// Signals bit 14: acceleration written by LTRJ and not yet transferred by STT.
  bool acceleration_loaded() const { return pending_acceleration_; }
  /// The last LTRJ control word (signals bits 11 and 12 are reported from it).
  uint16_t buffered_control_word() const { return buffer_control_; }
  /// Working registers (after STT).
  uint32_t acceleration() const { return acceleration_; }
  uint32_t velocity() const { return velocity_; }
  bool velocity_mode() const { return velocity_mode_; }

 private:
  enum class Phase : uint8_t {
    kOnTarget,    // stopped, trajectory complete
    kPosition,    // position-mode move toward target_fp_
    kVelocity,    // velocity mode, holding +-velocity_
    kSmoothStop,  // decelerating at acceleration_ to 0
    kAbruptStop,  // stop at the next sample (velocity := 0, target := position)
  };

  // Two's-complement wrap to 32 bits, like the chip's position registers.
  static constexpr int32_t WrapToInt32(int64_t v) {
    return static_cast<int32_t>(static_cast<uint32_t>(static_cast<uint64_t>(v)));
  }

  void StepPosition();
  void StepVelocity() {
    const int64_t a = acceleration_;
    const int64_t goal = forward_ ? int64_t{velocity_} : -int64_t{velocity_};
    velocity_fp_ += std::clamp(goal - velocity_fp_, -a, a);
    position_fp_ += velocity_fp_;
    target_fp_ = position_fp_;
  }
  void StepSmoothStop();
  void FinishAt(int64_t position_fp) {
    position_fp_ = position_fp;
    target_fp_ = position_fp;
    velocity_fp_ = 0;
    phase_ = Phase::kOnTarget;
  }

  // Input buffers (LTRJ).
  uint16_t buffer_control_ = 0;
  uint32_t buffer_acceleration_ = 0;
  uint32_t buffer_velocity_ = 0;
  int32_t buffer_position_ = 0;
  bool pending_acceleration_ = false;
  bool pending_velocity_ = false;
  bool pending_position_ = false;
  bool relative_acceleration_ = false;
  bool relative_velocity_ = false;
  bool relative_position_ = false;

  // Working registers (STT).
  uint32_t acceleration_ = 0;  // 16.16 counts/sample²
  uint32_t velocity_ = 0;      // 16.16 counts/sample, magnitude
  bool velocity_mode_ = false;
  bool forward_ = false;
  int64_t target_fp_ = 0;  // counts << 16

  // Generator state.
  Phase phase_ = Phase::kOnTarget;
  int64_t position_fp_ = 0;  // desired position, counts << 16
  int64_t velocity_fp_ = 0;  // desired velocity, signed 16.16 counts/sample
};

}  // namespace tvs::sim
