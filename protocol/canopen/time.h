// Time as the CANopen cores see it: a monotonic time point passed in by the caller
// (docs/architecture.md: cores do no I/O). Cores never read a clock; gateway/ passes
// steady_clock::now(), tests pass a fake `TimePoint{} + milliseconds(n)`.
#pragma once

#include <chrono>

namespace tvs::protocol::canopen {

using Clock = std::chrono::steady_clock;
using TimePoint = Clock::time_point;
using Duration = Clock::duration;

}  // namespace tvs::protocol::canopen
