#include "sim/lm629_trajectory.h"

#include <algorithm>

#include "lm629/commands.h"

namespace tvs::sim {
namespace {

using lm629::kTrajAccelerationRelative;
using lm629::kTrajForwardDirection;
using lm629::kTrajLoadAcceleration;
using lm629::kTrajLoadPosition;
using lm629::kTrajLoadVelocity;
using lm629::kTrajMotorOff;
using lm629::kTrajPositionRelative;
using lm629::kTrajStopAbruptly;
using lm629::kTrajStopSmoothly;
using lm629::kTrajVelocityMode;
using lm629::kTrajVelocityRelative;

constexpr int64_t kOne = int64_t{1} << 16;  // 1.0 in 16.16

// Data range of acceleration and velocity words (datasheet p20; lm629/commands.h).
uint32_t ClampWord(int64_t v) {
  return static_cast<uint32_t>(std::clamp<int64_t>(v, 0, lm629::kMaxVelocityWord));
}

// Distance covered by moving s, s-a, s-2a, ... while positive (all 16.16): with k = s / a,
// D(s) = (k+1)·s − a·k(k+1)/2. Bounded by ~2^60 for s, a < 2^30, so int64 is enough.
int64_t StoppingDistance(int64_t s, int64_t a) {
  const int64_t k = s / a;
  return (k + 1) * s - a * k * (k + 1) / 2;
}

}  // namespace

void Lm629Trajectory::Reset() { *this = Lm629Trajectory(); }

void Lm629Trajectory::LoadControlWord(uint16_t word) {
  buffer_control_ = word;
  // The relative bits travel with the data they describe.
  if (word & kTrajLoadAcceleration)
    relative_acceleration_ = (word & kTrajAccelerationRelative);
  if (word & kTrajLoadVelocity)
    relative_velocity_ = (word & kTrajVelocityRelative);
  if (word & kTrajLoadPosition)
    relative_position_ = (word & kTrajPositionRelative);
}

void Lm629Trajectory::LoadAcceleration(uint32_t acceleration) {
  buffer_acceleration_ = acceleration;
  pending_acceleration_ = true;
}

void Lm629Trajectory::LoadVelocity(uint32_t velocity) {
  buffer_velocity_ = velocity;
  pending_velocity_ = true;
}

void Lm629Trajectory::LoadPosition(int32_t position_counts) {
  buffer_position_ = position_counts;
  pending_position_ = true;
}

Lm629Trajectory::StartResult Lm629Trajectory::Start() {
  const bool moving_in_position_mode = !velocity_mode_ && phase_ != Phase::kOnTarget;
  if (pending_acceleration_ && moving_in_position_mode) {
    return StartResult::kRejectedAccelerationChange;
  }
  if (pending_acceleration_) {
    acceleration_ =
        relative_acceleration_
            ? ClampWord(int64_t{acceleration_} + static_cast<int32_t>(buffer_acceleration_))
            : ClampWord(buffer_acceleration_);
  }
  if (pending_velocity_) {
    velocity_ = relative_velocity_
                    ? ClampWord(int64_t{velocity_} + static_cast<int32_t>(buffer_velocity_))
                    : ClampWord(buffer_velocity_);
  }
  if (pending_position_) {
    const int64_t p = int64_t{buffer_position_} * kOne;
    target_fp_ = relative_position_ ? target_fp_ + p : p;
  }
  pending_acceleration_ = pending_velocity_ = pending_position_ = false;

  velocity_mode_ = (buffer_control_ & kTrajVelocityMode) != 0;
  forward_ = (buffer_control_ & kTrajForwardDirection) != 0;
  if (buffer_control_ & kTrajMotorOff) {
    velocity_fp_ = 0;
    target_fp_ = position_fp_;
    phase_ = Phase::kAbruptStop;
    return StartResult::kMotorOff;
  }
  if (buffer_control_ & kTrajStopAbruptly) {
    phase_ = Phase::kAbruptStop;
  } else if (buffer_control_ & kTrajStopSmoothly) {
    phase_ = Phase::kSmoothStop;
  } else {
    phase_ = velocity_mode_ ? Phase::kVelocity : Phase::kPosition;
  }
  return StartResult::kStarted;
}

void Lm629Trajectory::StepPosition() {
  const int64_t a = acceleration_;
  const int64_t vmax = velocity_;
  const int64_t diff = target_fp_ - position_fp_;
  // Direction toward the target; at the target with speed left, the target is behind us.
  const int64_t dir = diff > 0 ? 1 : diff < 0 ? -1 : (velocity_fp_ > 0 ? -1 : 1);
  const int64_t r = diff * dir;          // remaining distance, >= 0
  const int64_t w = velocity_fp_ * dir;  // speed toward the target (negative = away)
  if (r == 0 && w >= -a) {
    // On the target with at most one acceleration step of speed left: stop here.
    FinishAt(target_fp_);
    return;
  }
  int64_t w_next;
  if (a == 0) {
    w_next = w;  // cannot change speed at all (see header: never completes)
  } else if (w < 0) {
    // Moving away (target changed behind us): brake at a first, then come back.
    w_next = std::min<int64_t>(w + a, 0);
  } else {
    // Cruise candidate: accelerate toward vmax, or decelerate toward a lowered vmax.
    const int64_t c = w + a <= vmax ? w + a : (w <= vmax ? vmax : std::max(w - a, vmax));
    const int64_t floor_speed = std::max<int64_t>(w - a, 0);
    if (StoppingDistance(c, a) <= r) {
      w_next = c;
    } else {
      // Largest s < c with D(s) <= r. On the segment s in [m·a, (m+1)·a) D is linear:
      // D(s) = (m+1)·s − a·m(m+1)/2, with D(m·a) = a·m(m+1)/2. Find the segment, bounded
      // below by the slowest speed we may reach this sample (w − a).
      int64_t m = c / a;
      const int64_t m_low = floor_speed / a;
      while (m > m_low && a * m * (m + 1) / 2 > r) {
        --m;
      }
      const int64_t base = a * m * (m + 1) / 2;
      if (base > r) {
        w_next = floor_speed;  // cannot stop in time: brake at a and overshoot
      } else {
        w_next = std::max((r + base) / (m + 1), floor_speed);
      }
    }
  }
  velocity_fp_ = w_next * dir;
  position_fp_ += velocity_fp_;
}

void Lm629Trajectory::StepSmoothStop() {
  const int64_t a = acceleration_;
  const int64_t speed = velocity_fp_ < 0 ? -velocity_fp_ : velocity_fp_;
  const int64_t next = std::max<int64_t>(speed - a, 0);
  if (next == 0) {
    FinishAt(position_fp_);
    return;
  }
  velocity_fp_ = velocity_fp_ < 0 ? -next : next;
  position_fp_ += velocity_fp_;
}

void Lm629Trajectory::HoldAt(int32_t real_position_counts) {
  FinishAt(int64_t{real_position_counts} * kOne);
}

void Lm629Trajectory::ShiftOrigin(int32_t delta_counts) {
  const int64_t d = int64_t{delta_counts} * kOne;
  position_fp_ -= d;
  target_fp_ -= d;
}

}  // namespace tvs::sim
