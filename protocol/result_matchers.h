// GoogleMock matchers for Result, so a failing test prints the error it got. There is deliberately
// no IsNotOk(): a test asserts the specific error with IsError(E::kSomething).
#pragma once

#include <gmock/gmock.h>

#include "protocol/result.h"

namespace tvs::testing {

MATCHER(IsOk, "is a value") {
  if (arg.has_value())
    return true;
  *result_listener << "holds error " << ::testing::PrintToString(arg.error());
  return false;
}

MATCHER_P(IsOkAndHolds, m, "holds a value that matches") {
  if (!arg.has_value()) {
    *result_listener << "holds error " << ::testing::PrintToString(arg.error());
    return false;
  }
  return ::testing::ExplainMatchResult(m, arg.value(), result_listener);
}

MATCHER_P(IsError, e, "holds error " + ::testing::PrintToString(e)) {
  if (arg.has_value()) {
    *result_listener << "holds a value";
    return false;
  }
  if (arg.error() == e)
    return true;
  *result_listener << "holds error " << ::testing::PrintToString(arg.error());
  return false;
}

}  // namespace tvs::testing
