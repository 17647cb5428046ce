// Crash-safe file replacement for the stored parameter set (CiA 301 0x1010 "save"):
// write a temporary file in the same directory, fsync it, rename it over the target, fsync
// the directory. A crash at any point leaves either the old file or the new one, never a
// torn mix.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "gateway/sys_error.h"
#include "protocol/result.h"

namespace tvs::gateway {

/// Replaces `path` with `bytes` atomically. On error the previous file is untouched and the
/// temporary file is removed.
Result<void, SysError> WriteFileAtomically(const std::string& path, std::span<const uint8_t> bytes);

/// Reads the whole file. ENOENT when it does not exist (callers treat that as "no stored set").
Result<std::vector<uint8_t>, SysError> ReadWholeFile(const std::string& path);

}  // namespace tvs::gateway
