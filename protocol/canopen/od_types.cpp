#include "protocol/canopen/od_types.h"

#include <bit>
#include <cmath>

#include "protocol/bytes.h"
#include "protocol/result.h"

namespace tvs::protocol::canopen {

std::string_view DataTypeName(OdDataType type) {
  switch (type) {
    case OdDataType::kBoolean:
      return "BOOLEAN";
    case OdDataType::kInteger8:
      return "INTEGER8";
    case OdDataType::kInteger16:
      return "INTEGER16";
    case OdDataType::kInteger32:
      return "INTEGER32";
    case OdDataType::kUnsigned8:
      return "UNSIGNED8";
    case OdDataType::kUnsigned16:
      return "UNSIGNED16";
    case OdDataType::kUnsigned32:
      return "UNSIGNED32";
    case OdDataType::kReal32:
      return "REAL32";
    case OdDataType::kVisibleString:
      return "VISIBLE_STRING";
    case OdDataType::kOctetString:
      return "OCTET_STRING";
    case OdDataType::kDomain:
      return "DOMAIN";
  }
  return "UNKNOWN";
}

std::string_view EdsAccessName(OdAccess access) {
  switch (access) {
    case OdAccess::kRo:
      return "ro";
    case OdAccess::kWo:
      return "wo";
    case OdAccess::kRw:
      return "rw";
    case OdAccess::kRwr:
      return "rwr";
    case OdAccess::kRww:
      return "rww";
    case OdAccess::kConst:
      return "const";
  }
  return "ro";
}

void EncodeOdNumber(OdDataType type, double value, uint8_t* out) {
  GW_CHECK(IsNumeric(type));
  if (type == OdDataType::kReal32) {
    StoreLe32(out, std::bit_cast<uint32_t>(static_cast<float>(value)));
    return;
  }
  // Through int64: every INTEGER32 and UNSIGNED32 value fits, and the narrowing below wraps.
  const auto raw = static_cast<uint64_t>(static_cast<int64_t>(std::trunc(value)));
  switch (FixedSize(type)) {
    case 1:
      out[0] = static_cast<uint8_t>(raw);
      break;
    case 2:
      StoreLe16(out, static_cast<uint16_t>(raw));
      break;
    default:
      StoreLe32(out, static_cast<uint32_t>(raw));
      break;
  }
}

double DecodeOdNumber(OdDataType type, const uint8_t* in) {
  GW_CHECK(IsNumeric(type));
  switch (type) {
    case OdDataType::kBoolean:
    case OdDataType::kUnsigned8:
      return in[0];
    case OdDataType::kInteger8:
      return static_cast<int8_t>(in[0]);
    case OdDataType::kUnsigned16:
      return LoadLe16(in);
    case OdDataType::kInteger16:
      return static_cast<int16_t>(LoadLe16(in));
    case OdDataType::kUnsigned32:
      return LoadLe32(in);
    case OdDataType::kInteger32:
      return static_cast<int32_t>(LoadLe32(in));
    case OdDataType::kReal32:
      return std::bit_cast<float>(LoadLe32(in));
    default:
      return 0;
  }
}

}  // namespace tvs::protocol::canopen
