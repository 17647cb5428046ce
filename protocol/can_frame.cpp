#include "protocol/can_frame.h"

namespace tvs::protocol {
namespace {

constexpr char kHexUpper[] = "0123456789ABCDEF";

int HexValue(char c) {
  if (c >= '0' && c <= '9')
    return c - '0';
  if (c >= 'a' && c <= 'f')
    return c - 'a' + 10;
  if (c >= 'A' && c <= 'F')
    return c - 'A' + 10;
  return -1;
}

void AppendHex(std::string& out, uint32_t value, int digits) {
  for (int shift = (digits - 1) * 4; shift >= 0; shift -= 4) {
    out.push_back(kHexUpper[(value >> shift) & 0xF]);
  }
}

}  // namespace

std::string_view Describe(CanTextError e) {
  switch (e) {
    case CanTextError::kMissingSeparator:
      return "missing '#' between id and data";
    case CanTextError::kBadId:
      return "CAN id must be 3 (standard) or 8 (extended) hex digits";
    case CanTextError::kIdOutOfRange:
      return "CAN id out of range (standard <= 7FF, extended <= 1FFFFFFF)";
    case CanTextError::kBadHex:
      return "data must be hex digit pairs, optionally separated by '.'";
    case CanTextError::kOddDigits:
      return "data byte with a single hex digit";
    case CanTextError::kTooLong:
      return "more than 8 data bytes";
    case CanTextError::kBadRtrLength:
      return "remote frame length must be one digit 0-8";
    case CanTextError::kCanFdUnsupported:
      return "CAN FD frames ('##') are not supported";
  }
  return "unknown error";
}

Result<CanFrame, CanTextError> MakeCanFrame(uint32_t id,
                                            std::initializer_list<uint8_t> bytes,
                                            bool extended) {
  if (bytes.size() > kMaxCanDataLen)
    return Unexpected(CanTextError::kTooLong);
  if (id > (extended ? kMaxExtendedId : kMaxStandardId)) {
    return Unexpected(CanTextError::kIdOutOfRange);
  }
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.len = static_cast<uint8_t>(bytes.size());
  uint8_t i = 0;
  for (uint8_t b : bytes)
    f.data[i++] = b;
  return f;
}

std::string ToString(const CanFrame& frame) {
  std::string out;
  out.reserve(8 + 1 + 16);
  AppendHex(out, frame.id, frame.extended ? 8 : 3);
  out.push_back('#');
  if (frame.rtr) {
    out.push_back('R');
    if (frame.len > 0 && frame.len <= kMaxCanDataLen)
      out.push_back(kHexUpper[frame.len]);
    return out;
  }
  for (uint8_t i = 0; i < frame.len && i < kMaxCanDataLen; ++i)
    AppendHex(out, frame.data[i], 2);
  return out;
}

Result<CanFrame, CanTextError> ParseCanFrame(std::string_view text) {
  const size_t hash = text.find('#');
  if (hash == std::string_view::npos)
    return Unexpected(CanTextError::kMissingSeparator);
  const std::string_view id_text = text.substr(0, hash);
  std::string_view rest = text.substr(hash + 1);
  if (!rest.empty() && rest.front() == '#')
    return Unexpected(CanTextError::kCanFdUnsupported);

  CanFrame f;
  if (id_text.size() != 3 && id_text.size() != 8)
    return Unexpected(CanTextError::kBadId);
  f.extended = id_text.size() == 8;
  uint32_t id = 0;
  for (char c : id_text) {
    const int v = HexValue(c);
    if (v < 0)
      return Unexpected(CanTextError::kBadId);
    id = (id << 4) | static_cast<uint32_t>(v);
  }
  if (id > (f.extended ? kMaxExtendedId : kMaxStandardId)) {
    return Unexpected(CanTextError::kIdOutOfRange);
  }
  f.id = id;

  if (!rest.empty() && (rest.front() == 'R' || rest.front() == 'r')) {
    f.rtr = true;
    rest.remove_prefix(1);
    if (rest.empty())
      return f;
    if (rest.size() != 1 || rest[0] < '0' || rest[0] > '8') {
      return Unexpected(CanTextError::kBadRtrLength);
    }
    f.len = static_cast<uint8_t>(rest[0] - '0');
    return f;
  }

  size_t i = 0;
  while (i < rest.size()) {
    if (rest[i] == '.') {  // cansend allows '.' between bytes for readability
      ++i;
      continue;
    }
    const int hi = HexValue(rest[i]);
    if (hi < 0)
      return Unexpected(CanTextError::kBadHex);
    if (i + 1 >= rest.size())
      return Unexpected(CanTextError::kOddDigits);
    const int lo = HexValue(rest[i + 1]);
    if (lo < 0) {
      return Unexpected(rest[i + 1] == '.' ? CanTextError::kOddDigits : CanTextError::kBadHex);
    }
    if (f.len == kMaxCanDataLen)
      return Unexpected(CanTextError::kTooLong);
    f.data[f.len++] = static_cast<uint8_t>((hi << 4) | lo);
    i += 2;
  }
  return f;
}

}  // namespace tvs::protocol
