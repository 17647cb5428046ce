#include "sim/lm629_filter.h"

#include <algorithm>

namespace tvs::sim {
namespace {

constexpr int64_t kMax16 = 0x7FFF;
constexpr int64_t kMin16 = -0x8000;
constexpr int32_t kMax24 = 0x7FFFFF;  // 24-bit accumulator (datasheet p12)
constexpr int32_t kMin24 = -0x800000;

int16_t Saturate16(int64_t v) { return static_cast<int16_t>(std::clamp(v, kMin16, kMax16)); }

}  // namespace

void Lm629Filter::Reset() { *this = Lm629Filter(); }

void Lm629Filter::LoadControlWord(uint16_t word) { buffer_.ds = static_cast<uint8_t>(word >> 8); }

void Lm629Filter::ClearHistory() {
  accumulator_ = 0;
  previous_error_ = 0;
  derivative_term_ = 0;
  integral_term_ = 0;
  countdown_ = 0;
}

int16_t Lm629Filter::Step(int32_t desired_position, int32_t real_position) {
  if (update_pending_) {
    working_ = buffer_;
    update_pending_ = false;
    countdown_ = 0;
  }
  const int32_t e = Saturate16(int64_t{desired_position} - real_position);
  error_ = static_cast<int16_t>(e);

  const int64_t p = int64_t{working_.kp} * e;

  accumulator_ = std::clamp(accumulator_ + e, kMin24, kMax24);
  const int64_t il = working_.il;
  const int64_t i = std::clamp(int64_t{working_.ki} * (accumulator_ >> 8), -il, il);
  integral_term_ = Saturate16(i);

  if (countdown_ == 0) {
    derivative_term_ = int64_t{working_.kd} * (e - previous_error_);
    previous_error_ = e;
    countdown_ = working_.ds;
  } else {
    --countdown_;
  }

  output_ = Saturate16(p + integral_term_ + derivative_term_);
  return output_;
}

}  // namespace tvs::sim
