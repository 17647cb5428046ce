// SDO abort codes: the error vocabulary at the CANopen edge (CiA 301 v4.2 §7.2.4.3.17, the
// complete list, CiA 301 v4.2 table 22). Internal errors become one of these in exactly
// one mapping function per layer (e.g. ToSdoAbort(Lm629Error) in the drive).
#pragma once

#include <cstdint>
#include <string_view>

namespace tvs::protocol::canopen {

enum class SdoAbort : uint32_t {
  kToggleBit = 0x05030000,              // toggle bit not alternated
  kTimeout = 0x05040000,                // SDO protocol timed out
  kUnknownCommand = 0x05040001,         // client/server command specifier not valid or unknown
  kInvalidBlockSize = 0x05040002,       // block mode only
  kInvalidSequence = 0x05040003,        // block mode only
  kCrcError = 0x05040004,               // block mode only
  kOutOfMemory = 0x05040005,            //
  kUnsupportedAccess = 0x06010000,      // unsupported access to an object
  kWriteOnly = 0x06010001,              // attempt to read a write-only object
  kReadOnly = 0x06010002,               // attempt to write a read-only object
  kNoObject = 0x06020000,               // object does not exist in the object dictionary
  kNotMappable = 0x06040041,            // object cannot be mapped to the PDO
  kPdoLength = 0x06040042,              // mapped objects would exceed the PDO length
  kParameterIncompatible = 0x06040043,  // general parameter incompatibility
  kInternalIncompatible = 0x06040047,   // general internal incompatibility in the device
  kHardware = 0x06060000,               // access failed due to a hardware error
  kTypeMismatch = 0x06070010,           // data type / length of service parameter does not match
  kLengthTooHigh = 0x06070012,          // length of service parameter too high
  kLengthTooLow = 0x06070013,           // length of service parameter too low
  kNoSubIndex = 0x06090011,             // sub-index does not exist
  kInvalidValue = 0x06090030,           // invalid value for parameter (download only)
  kValueTooHigh = 0x06090031,           // value of parameter written too high (download only)
  kValueTooLow = 0x06090032,            // value of parameter written too low (download only)
  kMaxLessThanMin = 0x06090036,         // maximum value is less than minimum value
  kNoResource = 0x060A0023,             // resource not available: SDO connection
  kGeneral = 0x08000000,                // general error
  kDataTransfer = 0x08000020,           // data cannot be transferred or stored to the application
  kLocalControl = 0x08000021,           // ... because of local control
  kDeviceState = 0x08000022,            // ... because of the present device state
  kNoOd = 0x08000023,                   // object dictionary dynamic generation fails / no OD
  kNoData = 0x08000024,                 // no data available
};

/// The standard's wording of `abort`, e.g. "Object does not exist in the object dictionary";
/// "Unknown abort code" for a value outside the list (a master may send anything).
std::string_view Describe(SdoAbort abort);

}  // namespace tvs::protocol::canopen
