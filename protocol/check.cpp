#include <cstdio>
#include <cstdlib>

#include "protocol/result.h"

namespace tvs::internal {

void CheckFailed(const char* expr, const char* file, int line) {
  std::fprintf(stderr, "GW_CHECK failed: %s at %s:%d\n", expr, file, line);
  std::abort();
}

}  // namespace tvs::internal
