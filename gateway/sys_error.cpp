#include "gateway/sys_error.h"

#include <cstring>

namespace tvs::gateway {

std::string SysError::Describe() const {
  std::string out = context;
  out += ": ";
  out += std::strerror(err);
  if (const char* name = strerrorname_np(err)) {
    out += " (";
    out += name;
    out += ")";
  }
  return out;
}

SysError LastSysError(std::string context) { return SysError{errno, std::move(context)}; }

}  // namespace tvs::gateway
