#include "protocol/canopen/sdo_abort.h"

namespace tvs::protocol::canopen {

std::string_view Describe(SdoAbort abort) {
  switch (abort) {
    case SdoAbort::kToggleBit:
      return "Toggle bit not alternated";
    case SdoAbort::kTimeout:
      return "SDO protocol timed out";
    case SdoAbort::kUnknownCommand:
      return "Client/server command specifier not valid or unknown";
    case SdoAbort::kInvalidBlockSize:
      return "Invalid block size";
    case SdoAbort::kInvalidSequence:
      return "Invalid sequence number";
    case SdoAbort::kCrcError:
      return "CRC error";
    case SdoAbort::kOutOfMemory:
      return "Out of memory";
    case SdoAbort::kUnsupportedAccess:
      return "Unsupported access to an object";
    case SdoAbort::kWriteOnly:
      return "Attempt to read a write only object";
    case SdoAbort::kReadOnly:
      return "Attempt to write a read only object";
    case SdoAbort::kNoObject:
      return "Object does not exist in the object dictionary";
    case SdoAbort::kNotMappable:
      return "Object cannot be mapped to the PDO";
    case SdoAbort::kPdoLength:
      return "The number and length of the objects to be mapped would exceed PDO length";
    case SdoAbort::kParameterIncompatible:
      return "General parameter incompatibility reason";
    case SdoAbort::kInternalIncompatible:
      return "General internal incompatibility in the device";
    case SdoAbort::kHardware:
      return "Access failed due to a hardware error";
    case SdoAbort::kTypeMismatch:
      return "Data type does not match, length of service parameter does not match";
    case SdoAbort::kLengthTooHigh:
      return "Data type does not match, length of service parameter too high";
    case SdoAbort::kLengthTooLow:
      return "Data type does not match, length of service parameter too low";
    case SdoAbort::kNoSubIndex:
      return "Sub-index does not exist";
    case SdoAbort::kInvalidValue:
      return "Invalid value for parameter";
    case SdoAbort::kValueTooHigh:
      return "Value of parameter written too high";
    case SdoAbort::kValueTooLow:
      return "Value of parameter written too low";
    case SdoAbort::kMaxLessThanMin:
      return "Maximum value is less than minimum value";
    case SdoAbort::kNoResource:
      return "Resource not available: SDO connection";
    case SdoAbort::kGeneral:
      return "General error";
    case SdoAbort::kDataTransfer:
      return "Data cannot be transferred or stored to the application";
    case SdoAbort::kLocalControl:
      return "Data cannot be transferred or stored to the application because of local control";
    case SdoAbort::kDeviceState:
      return "Data cannot be transferred or stored to the application because of the present "
             "device state";
    case SdoAbort::kNoOd:
      return "Object dictionary dynamic generation fails or no object dictionary is present";
    case SdoAbort::kNoData:
      return "No data available";
  }
  return "Unknown abort code";
}

}  // namespace tvs::protocol::canopen
