#include "sim/lm629_filter.h"

namespace tvs::sim {

void Lm629Filter::Reset() { *this = Lm629Filter(); }

void Lm629Filter::LoadControlWord(uint16_t word) { buffer_.ds = static_cast<uint8_t>(word >> 8); }

void Lm629Filter::ClearHistory() {
  accumulator_ = 0;
  previous_error_ = 0;
  derivative_term_ = 0;
  integral_term_ = 0;
  countdown_ = 0;
}

}  // namespace tvs::sim
