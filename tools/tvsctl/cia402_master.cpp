#include "tools/tvsctl/cia402_master.h"

#include <cstdio>

#include "protocol/bytes.h"

namespace tvs::tvsctl {
namespace {

using std::chrono::milliseconds;

std::string Hex(uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
  return buf;
}

std::string Ms(milliseconds ms) { return std::to_string(ms.count()) + " ms"; }

uint16_t Statusword(std::span<const uint8_t> last) {
  return static_cast<uint16_t>(LoadLeValue(last));
}

int32_t Int32(std::span<const uint8_t> last) { return static_cast<int32_t>(LoadLeValue(last)); }

bool Faulted(uint16_t sw) {
  const Cia402State s = DecodeState(sw);
  return s == Cia402State::kFault || s == Cia402State::kFaultReactionActive;
}

FailOp FaultFail(uint16_t sw) {
  return FailOp{"drive reports " + std::string(StateName(DecodeState(sw))) + " (statusword " +
                Hex(sw, 4) + "); see tvsctl status, then tvsctl fault-reset"};
}

constexpr SdoReadOp kReadStatusword{0x6041, 0};
constexpr SdoReadOp kReadModeDisplay{0x6061, 0};
constexpr SdoReadOp kReadPosition{0x6064, 0};

}  // namespace

SdoWriteOp WriteU8(uint16_t index, uint8_t sub, uint8_t value) {
  return SdoWriteOp{index, sub, {value}};
}
SdoWriteOp WriteU16(uint16_t index, uint8_t sub, uint16_t value) {
  SdoWriteOp op{index, sub, std::vector<uint8_t>(2)};
  tvs::StoreLe16(op.data.data(), value);
  return op;
}
SdoWriteOp WriteU32(uint16_t index, uint8_t sub, uint32_t value) {
  SdoWriteOp op{index, sub, std::vector<uint8_t>(4)};
  tvs::StoreLe32(op.data.data(), value);
  return op;
}
SdoWriteOp WriteI8(uint16_t index, uint8_t sub, int8_t value) {
  return WriteU8(index, sub, static_cast<uint8_t>(value));
}
SdoWriteOp WriteI32(uint16_t index, uint8_t sub, int32_t value) {
  return WriteU32(index, sub, static_cast<uint32_t>(value));
}

uint32_t LoadLeValue(std::span<const uint8_t> bytes) {
  uint32_t v = 0;
  for (size_t i = 0; i < bytes.size() && i < 4; ++i) {
    v |= static_cast<uint32_t>(bytes[i]) << (8 * i);
  }
  return v;
}

Result<std::string, MasterError> RunProcedure(Procedure& p, SdoExecutor& exec) {
  std::vector<uint8_t> last;
  for (;;) {
    MasterOp op = p.Next(last, exec.Now());
    last.clear();
    if (std::string line = p.TakeProgress(); !line.empty()) {
      exec.Progress(line);
    }
    if (const auto* read = std::get_if<SdoReadOp>(&op)) {
      auto r = exec.Read(read->index, read->sub);
      if (!r.has_value()) {
        return Unexpected(MasterError{.kind = r.error() == SdoAbort::kTimeout
                                                  ? MasterError::Kind::kNoAnswer
                                                  : MasterError::Kind::kAbort,
                                      .upload = true,
                                      .index = read->index,
                                      .sub = read->sub,
                                      .code = r.error()});
      }
      last = std::move(r).value();
    } else if (const auto* write = std::get_if<SdoWriteOp>(&op)) {
      auto r = exec.Write(write->index, write->sub, write->data);
      if (!r.has_value()) {
        return Unexpected(MasterError{.kind = r.error() == SdoAbort::kTimeout
                                                  ? MasterError::Kind::kNoAnswer
                                                  : MasterError::Kind::kAbort,
                                      .upload = false,
                                      .index = write->index,
                                      .sub = write->sub,
                                      .code = r.error()});
      }
    } else if (const auto* wait = std::get_if<WaitOp>(&op)) {
      exec.Wait(wait->duration);
    } else if (auto* done = std::get_if<DoneOp>(&op)) {
      return std::move(done->summary);
    } else {
      return Unexpected(
          MasterError{.kind = MasterError::Kind::kFailed, .message = std::get<FailOp>(op).message});
    }
  }
}

std::string Describe(const MasterError& e, milliseconds sdo_timeout) {
  const std::string where = Hex(e.index, 4) + ":" + Hex(e.sub, 2).substr(2);
  switch (e.kind) {
    case MasterError::Kind::kNoAnswer:
      return "no answer to SDO " + std::string(e.upload ? "upload " : "download ") + where +
             " within " + Ms(sdo_timeout);
    case MasterError::Kind::kAbort:
      return "SDO abort " + Hex(static_cast<uint32_t>(e.code), 8) + ": " +
             std::string(protocol::canopen::Describe(e.code));
    case MasterError::Kind::kFailed:
      break;
  }
  return e.message;
}

int ExitCode(const MasterError& e) {
  switch (e.kind) {
    case MasterError::Kind::kNoAnswer:
      return 3;
    case MasterError::Kind::kAbort:
      return 4;
    case MasterError::Kind::kFailed:
      break;
  }
  return 5;
}

std::optional<uint16_t> NextControlword(Cia402State from, Cia402State to) {
  if (from == to) {
    return std::nullopt;
  }
  switch (from) {
    case Cia402State::kSwitchOnDisabled:
      return to == Cia402State::kOperationEnabled ? std::optional<uint16_t>(kCwShutdown)
                                                  : std::nullopt;
    case Cia402State::kReadyToSwitchOn:
      return to == Cia402State::kOperationEnabled ? kCwSwitchOn : kCwDisableVoltage;
    case Cia402State::kSwitchedOn:
      return to == Cia402State::kOperationEnabled ? kCwEnableOperation : kCwDisableVoltage;
    case Cia402State::kOperationEnabled:
      return kCwDisableVoltage;
    case Cia402State::kQuickStopActive:
      // Back through Switch on disabled: transition 16 (QSA → OE) exists only for quick stop
      // option codes 5..8, and 0x00 works for every option code.
      return kCwDisableVoltage;
    case Cia402State::kNotReadyToSwitchOn:
    case Cia402State::kFaultReactionActive:
    case Cia402State::kFault:
    case Cia402State::kUnknown:
      break;
  }
  return std::nullopt;
}

// ---- EnableProcedure --------------------------------------------------------------------

EnableProcedure::EnableProcedure(Cia402State target, milliseconds timeout)
    : target_(target), timeout_(timeout) {}

MasterOp EnableProcedure::Next(std::span<const uint8_t> last, TimePoint now) {
  if (!start_) {
    start_ = now;
    reading_ = true;
    return kReadStatusword;
  }
  if (!reading_) {
    reading_ = true;
    return kReadStatusword;
  }
  reading_ = false;
  const uint16_t sw = Statusword(last);
  const Cia402State state = DecodeState(sw);
  if (state == target_) {
    return DoneOp{std::string(StateName(state)) + " (statusword " + Hex(sw, 4) + ")"};
  }
  if (state == Cia402State::kFault) {
    return FaultFail(sw);
  }
  if (now - *start_ >= timeout_) {
    return FailOp{"did not reach " + std::string(StateName(target_)) + " within " + Ms(timeout_) +
                  " (state " + std::string(StateName(state)) + ", statusword " + Hex(sw, 4) + ")"};
  }
  const std::optional<uint16_t> cw = NextControlword(state, target_);
  if (cw && (cw != last_cw_ || state != last_state_)) {
    last_cw_ = cw;
    last_state_ = state;
    progress_ = std::string(StateName(state)) + " -> controlword " + Hex(*cw, 4);
    return WriteU16(0x6040, 0, *cw);
  }
  return WaitOp{kPollPeriod};
}

// ---- FaultResetProcedure ----------------------------------------------------------------

MasterOp FaultResetProcedure::Next(std::span<const uint8_t> last, TimePoint now) {
  switch (step_) {
    case 0:
      start_ = now;
      step_ = 1;
      return WriteU16(0x6040, 0, 0x0000);
    case 1:
      step_ = 2;
      return WriteU16(0x6040, 0, kCwFaultReset);
    case 2:
      step_ = 3;
      return kReadStatusword;
    default:
      break;
  }
  const uint16_t sw = Statusword(last);
  if (!Faulted(sw)) {
    return DoneOp{std::string(StateName(DecodeState(sw))) + " (statusword " + Hex(sw, 4) + ")"};
  }
  if (now - *start_ >= timeout_) {
    return FailOp{"still in " + std::string(StateName(DecodeState(sw))) + " " + Ms(timeout_) +
                  " after the fault reset (statusword " + Hex(sw, 4) + ")"};
  }
  step_ = 2;
  return WaitOp{kPollPeriod};
}

// ---- Mode procedures --------------------------------------------------------------------

std::optional<MasterOp> ModeProcedure::Prefix(std::span<const uint8_t> last, TimePoint now) {
  switch (prefix_step_) {
    case 0:
      start_ = now;
      prefix_step_ = 1;
      return kReadStatusword;
    case 1: {
      const uint16_t sw = Statusword(last);
      const Cia402State state = DecodeState(sw);
      if (Faulted(sw)) {
        return FaultFail(sw);
      }
      if (state != Cia402State::kOperationEnabled) {
        return FailOp{"drive is " + std::string(StateName(state)) + " (statusword " + Hex(sw, 4) +
                      "), not Operation enabled; run tvsctl enable first"};
      }
      prefix_step_ = 2;
      return WriteI8(0x6060, 0, mode_);
    }
    case 2:
      prefix_step_ = 3;
      return kReadModeDisplay;
    case 3: {
      const int8_t shown = last.empty() ? 0 : static_cast<int8_t>(last[0]);
      if (shown == mode_) {
        prefix_step_ = 4;
        return std::nullopt;
      }
      if (TimedOut(now)) {
        return FailOp{"modes of operation display 0x6061 shows " + ModeName(shown) + ", not " +
                      ModeName(mode_) + ", after " + Ms(timeout_)};
      }
      prefix_step_ = 2;
      return WaitOp{kPollPeriod};
    }
    default:
      return std::nullopt;
  }
}

MoveProcedure::MoveProcedure(MoveParams params)
    : ModeProcedure(kModeProfilePosition, params.timeout), params_(params) {
  if (params_.velocity_rpm) {
    setup_.push_back(WriteU32(0x6081, 0, *params_.velocity_rpm));
  }
  if (params_.acceleration_rpm_s) {
    setup_.push_back(WriteU32(0x6083, 0, *params_.acceleration_rpm_s));
    setup_.push_back(WriteU32(0x6084, 0, *params_.acceleration_rpm_s));
  }
  setup_.push_back(WriteI32(0x607A, 0, params_.target));
  const uint16_t rel = params_.relative ? kCwRelative : 0;
  setup_.push_back(WriteU16(0x6040, 0, kCwEnableOperation | rel));
  setup_.push_back(WriteU16(0x6040, 0, kCwEnableOperation | kCwNewSetPoint | rel));
}

MasterOp MoveProcedure::Next(std::span<const uint8_t> last, TimePoint now) {
  if (auto op = Prefix(last, now)) {
    return *op;
  }
  const uint16_t rel = params_.relative ? kCwRelative : 0;
  const std::string target =
      std::to_string(params_.target) + (params_.relative ? " (relative)" : "");
  switch (step_) {
    case 0:
      if (setup_done_ < setup_.size()) {
        return setup_[setup_done_++];
      }
      step_ = 1;
      return kReadStatusword;
    case 1: {  // waiting for the set-point acknowledge
      const uint16_t sw = Statusword(last);
      if (Faulted(sw)) {
        return FaultFail(sw);
      }
      if (sw & kSwBit12) {
        step_ = 2;
        return WriteU16(0x6040, 0, kCwEnableOperation | rel);
      }
      if (TimedOut(now)) {
        return FailOp{"set-point not acknowledged (statusword bit 12) within " + Ms(timeout_) +
                      " (statusword " + Hex(sw, 4) + ")"};
      }
      step_ = 5;
      return WaitOp{kPollPeriod};
    }
    case 5:
      step_ = 1;
      return kReadStatusword;
    case 2:
      if (!params_.wait_target) {
        return DoneOp{"set-point acknowledged: target " + target};
      }
      [[fallthrough]];
    case 6:
      step_ = 3;
      return kReadStatusword;
    case 3: {
      statusword_ = Statusword(last);
      if (Faulted(statusword_)) {
        return FaultFail(statusword_);
      }
      if (statusword_ & kSwBit13) {
        return FailOp{"following error (statusword " + Hex(statusword_, 4) + ")"};
      }
      step_ = 4;
      return kReadPosition;
    }
    case 4: {
      const int32_t position = Int32(last);
      progress_ = "position " + std::to_string(position) + " target " + target + " statusword " +
                  Hex(statusword_, 4);
      if (statusword_ & kSwTargetReached) {
        return DoneOp{"target reached: position " + std::to_string(position)};
      }
      if (TimedOut(now)) {
        return FailOp{"target " + target + " not reached within " + Ms(timeout_) + " (position " +
                      std::to_string(position) + ", statusword " + Hex(statusword_, 4) + ")"};
      }
      step_ = 6;
      return WaitOp{kPollPeriod};
    }
    default:
      break;
  }
  return FailOp{"internal error: move step " + std::to_string(step_)};
}

JogProcedure::JogProcedure(int32_t velocity_rpm, milliseconds timeout)
    : ModeProcedure(kModeProfileVelocity, timeout), velocity_rpm_(velocity_rpm) {}

MasterOp JogProcedure::Next(std::span<const uint8_t> last, TimePoint now) {
  if (auto op = Prefix(last, now)) {
    return *op;
  }
  switch (step_++) {
    case 0:
      return WriteI32(0x60FF, 0, velocity_rpm_);
    case 1:
      return WriteU16(0x6040, 0, kCwEnableOperation);
    default:
      return DoneOp{"target velocity " + std::to_string(velocity_rpm_) + " rpm"};
  }
}

HomeProcedure::HomeProcedure(int8_t method, milliseconds timeout)
    : ModeProcedure(kModeHoming, timeout), method_(method) {}

MasterOp HomeProcedure::Next(std::span<const uint8_t> last, TimePoint now) {
  if (auto op = Prefix(last, now)) {
    return *op;
  }
  switch (step_) {
    case 0:
      step_ = 1;
      return WriteI8(0x6098, 0, method_);
    case 1:
      step_ = 2;
      return WriteU16(0x6040, 0, kCwEnableOperation);
    case 2:
      step_ = 3;
      return WriteU16(0x6040, 0, kCwEnableOperation | kCwNewSetPoint);
    case 3:
      step_ = 4;
      return kReadStatusword;
    case 4: {
      const uint16_t sw = Statusword(last);
      if (Faulted(sw)) {
        return FaultFail(sw);
      }
      const HomingStatus h = DecodeHomingStatus(sw);
      if (h == HomingStatus::kDone) {
        step_ = 5;
        return WriteU16(0x6040, 0, kCwEnableOperation);
      }
      if (h == HomingStatus::kErrorMoving || h == HomingStatus::kErrorStandstill) {
        return FailOp{std::string(Describe(h)) + " (statusword " + Hex(sw, 4) + ")"};
      }
      if (TimedOut(now)) {
        return FailOp{"homing not done within " + Ms(timeout_) + ": " + std::string(Describe(h)) +
                      " (statusword " + Hex(sw, 4) + ")"};
      }
      step_ = 3;
      return WaitOp{kPollPeriod};
    }
    default:
      return DoneOp{"homing done (method " + std::to_string(method_) + ")"};
  }
}

// ---- PDO mapping ------------------------------------------------------------------------

std::vector<SdoWriteOp> PdoMapWrites(PdoKind kind,
                                     uint8_t n,
                                     uint32_t cob_id,
                                     std::span<const uint32_t> entries,
                                     std::optional<uint8_t> transmission) {
  const uint16_t comm = PdoCommIndex(kind, n);
  const uint16_t map = PdoMapIndex(kind, n);
  std::vector<SdoWriteOp> w;
  w.push_back(WriteU32(comm, 1, cob_id | kPdoInvalid));
  if (transmission) {
    w.push_back(WriteU8(comm, 2, *transmission));
  }
  w.push_back(WriteU8(map, 0, 0));
  for (size_t i = 0; i < entries.size(); ++i) {
    w.push_back(WriteU32(map, static_cast<uint8_t>(i + 1), entries[i]));
  }
  w.push_back(WriteU8(map, 0, static_cast<uint8_t>(entries.size())));
  w.push_back(WriteU32(comm, 1, cob_id & ~kPdoInvalid));
  return w;
}

PdoMapProcedure::PdoMapProcedure(PdoKind kind,
                                 uint8_t n,
                                 std::vector<uint32_t> entries,
                                 std::optional<uint8_t> transmission)
    : kind_(kind), n_(n), entries_(std::move(entries)), transmission_(transmission) {}

MasterOp PdoMapProcedure::Next(std::span<const uint8_t> last, TimePoint /*now*/) {
  if (!read_) {
    read_ = true;
    return SdoReadOp{PdoCommIndex(kind_, n_), 1};
  }
  if (writes_.empty() && next_ == 0) {
    writes_ = PdoMapWrites(kind_, n_, LoadLeValue(last), entries_, transmission_);
  }
  if (next_ < writes_.size()) {
    return writes_[next_++];
  }
  std::string summary =
      std::string(kind_ == PdoKind::kRpdo ? "RPDO" : "TPDO") + std::to_string(n_) + " mapped:";
  for (uint32_t e : entries_) {
    summary += " " + DescribeMapEntry(e);
  }
  return DoneOp{summary};
}

std::vector<PdoValue> UnpackPdo(std::span<const uint32_t> entries,
                                std::span<const uint8_t> payload) {
  std::vector<PdoValue> out;
  size_t offset = 0;
  for (uint32_t entry : entries) {
    const size_t bytes = (entry & 0xFF) / 8;
    const uint16_t index = static_cast<uint16_t>(entry >> 16);
    const uint8_t sub = static_cast<uint8_t>(entry >> 8);
    const bool dummy = index >= 0x0001 && index <= 0x0007 && sub == 0;
    if (bytes >= 1 && bytes <= 4 && offset + bytes <= payload.size() && !dummy) {
      out.push_back(PdoValue{index, sub, LoadLeValue(payload.subspan(offset, bytes))});
    }
    offset += bytes;
  }
  return out;
}

std::string DescribeMapEntry(uint32_t entry) {
  return Hex(entry >> 16, 4) + ":" + Hex((entry >> 8) & 0xFF, 2).substr(2) + " " +
         std::to_string(entry & 0xFF) + " bit";
}

// ---- Gains --------------------------------------------------------------------------------

GainLayout DetectGainLayout(uint32_t vendor_id, uint32_t product_code) {
  constexpr uint32_t kMaxon = 0x000000FB;  // maxon motor ag vendor-ID
  if (vendor_id != kMaxon) {
    return GainLayout::kTvs;
  }
  switch (product_code >> 16) {
    case 0x6150:  // EPOS4 (EtherCAT product code 0x61500000, maxon ESI)
    case 0x6950:  // EPOS4 Micro 24/5
    case 0x6552:  // another maxon EPOS4 code
      return GainLayout::kEpos4;
    default:
      return GainLayout::kEpos2;
  }
}

GainObjects GainObjectsOf(GainLayout layout) {
  switch (layout) {
    case GainLayout::kEpos2:
      return {0x60FB, 2, "EPOS2"};
    case GainLayout::kEpos4:
      return {0x30A1, 4, "EPOS4"};
    case GainLayout::kTvs:
      break;
  }
  return {0x60FB, 2, "tvs-gatewayd"};
}

}  // namespace tvs::tvsctl
