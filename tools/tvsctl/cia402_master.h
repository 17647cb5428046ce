// Master-side CiA 402 / CiA 301 sequences for tvsctl, with no I/O (docs/architecture.md: cores do
// no I/O): each sequence is a Procedure that, given the bytes its last SDO read returned and the
// current time, names the next operation (SDO read, SDO write, wait, done, failed). RunProcedure()
// drives one over an SdoExecutor: tvsctl's main.cpp implements that over SocketCAN with the
// SdoClient, the unit tests over a scripted drive with a fake clock.
//
// Sequences (CiA 301 PDO configuration; CiA 402 power state machine, controlword,
// statusword and modes):
// - EnableProcedure: statusword-driven path to Operation enabled (0x06 → 0x07 → 0x0F) or to
//   Switch on disabled (0x00); refuses a node in Fault (use FaultResetProcedure).
// - FaultResetProcedure: 0x0000 then 0x0080 (rising edge of bit 7, as python-canopen).
// - MoveProcedure: profile position (0x6060 = 1, 0x6081/0x6083/0x6084, 0x607A,
//   0x0F → 0x1F (0x5F relative), wait for bit 12, clear bit 4, wait for bit 10).
// - JogProcedure: profile velocity (0x6060 = 3, 0x60FF, 0x0F).
// - HomeProcedure: homing (0x6060 = 6, 0x6098, 0x0F → 0x1F, wait for status 0x1400).
// - PdoMapProcedure: the CiA 301 dynamic mapping procedure (invalidate COB-ID, sub0 = 0,
//   entries, sub0 = n, validate).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "protocol/canopen/sdo_abort.h"
#include "protocol/canopen/time.h"
#include "protocol/result.h"
#include "tools/tvsctl/statusword.h"

namespace tvs::tvsctl {

using protocol::canopen::SdoAbort;
using protocol::canopen::TimePoint;

struct SdoReadOp {
  uint16_t index = 0;
  uint8_t sub = 0;
  friend bool operator==(const SdoReadOp&, const SdoReadOp&) = default;
};
struct SdoWriteOp {
  uint16_t index = 0;
  uint8_t sub = 0;
  std::vector<uint8_t> data;
  friend bool operator==(const SdoWriteOp&, const SdoWriteOp&) = default;
};
struct WaitOp {
  std::chrono::milliseconds duration{0};
};
struct DoneOp {
  std::string summary;  // final line for the user
};
struct FailOp {
  std::string message;  // why the drive did not do what was asked
};
using MasterOp = std::variant<SdoReadOp, SdoWriteOp, WaitOp, DoneOp, FailOp>;

SdoWriteOp WriteU8(uint16_t index, uint8_t sub, uint8_t value);
SdoWriteOp WriteU16(uint16_t index, uint8_t sub, uint16_t value);
SdoWriteOp WriteU32(uint16_t index, uint8_t sub, uint32_t value);
SdoWriteOp WriteI8(uint16_t index, uint8_t sub, int8_t value);
SdoWriteOp WriteI32(uint16_t index, uint8_t sub, int32_t value);
/// Little-endian value of up to 4 bytes (shorter values zero-extended; longer: first 4).
uint32_t LoadLeValue(std::span<const uint8_t> bytes);

/// A master-side sequence. Next() is called first with empty `last`; after an SdoReadOp it
/// receives the bytes read; after any other op, empty. It must end with DoneOp or FailOp.
/// SDO errors never reach it: RunProcedure() stops at the first one.
class Procedure {
 public:
  virtual ~Procedure() = default;
  virtual MasterOp Next(std::span<const uint8_t> last, TimePoint now) = 0;
  /// A line to show the user since the last call ("" if none): move's progress.
  std::string TakeProgress() { return std::exchange(progress_, std::string()); }

 protected:
  std::string progress_;
};

/// How RunProcedure() reaches the node. Read/Write return the SDO result (kTimeout when the
/// node did not answer); Wait lets time pass; Now reads the clock (fake in tests).
class SdoExecutor {
 public:
  virtual ~SdoExecutor() = default;
  virtual Result<std::vector<uint8_t>, SdoAbort> Read(uint16_t index, uint8_t sub) = 0;
  virtual Result<void, SdoAbort> Write(uint16_t index,
                                       uint8_t sub,
                                       std::span<const uint8_t> data) = 0;
  virtual void Wait(std::chrono::milliseconds duration) = 0;
  virtual TimePoint Now() = 0;
  /// Receives Procedure::TakeProgress() lines; default: ignored.
  virtual void Progress(const std::string& /*line*/) {}
};

/// Why a procedure stopped without DoneOp.
struct MasterError {
  enum class Kind : uint8_t { kNoAnswer, kAbort, kFailed } kind = Kind::kFailed;
  bool upload = true;  // kNoAnswer/kAbort: which transfer
  uint16_t index = 0;
  uint8_t sub = 0;
  SdoAbort code = SdoAbort::kGeneral;
  std::string message{};  // kFailed
};

/// Runs `p` to its end. @returns DoneOp's summary, or the first SDO error (kNoAnswer for
/// kTimeout, kAbort otherwise) or FailOp (kFailed).
Result<std::string, MasterError> RunProcedure(Procedure& p, SdoExecutor& exec);

/// "no answer to SDO upload 0x1000:00 within 1000 ms", "SDO abort 0x06020000: Object does
/// not exist in the object dictionary", or the FailOp message.
std::string Describe(const MasterError& e, std::chrono::milliseconds sdo_timeout);
/// Exit codes (docs/tvsctl.md): 3 no answer, 4 SDO abort, 5 the drive failed the procedure.
int ExitCode(const MasterError& e);

/// The controlword that moves a drive in `from` one step towards `to` (kOperationEnabled or
/// kSwitchOnDisabled), or nullopt when no command helps (already there, Fault, or a state the
/// drive leaves by itself: Not ready to switch on, Fault reaction active).
std::optional<uint16_t> NextControlword(Cia402State from, Cia402State to);

/// Polling period while waiting for the drive (statusword, 0x6061).
inline constexpr std::chrono::milliseconds kPollPeriod{10};

class EnableProcedure : public Procedure {
 public:
  /// `target`: kOperationEnabled (enable) or kSwitchOnDisabled (disable).
  EnableProcedure(Cia402State target, std::chrono::milliseconds timeout);
  MasterOp Next(std::span<const uint8_t> last, TimePoint now) override;

 private:
  Cia402State target_;
  std::chrono::milliseconds timeout_;
  std::optional<TimePoint> start_;
  bool reading_ = false;
  std::optional<uint16_t> last_cw_;
  std::optional<Cia402State> last_state_;
};

class FaultResetProcedure : public Procedure {
 public:
  explicit FaultResetProcedure(std::chrono::milliseconds timeout) : timeout_(timeout) {}
  MasterOp Next(std::span<const uint8_t> last, TimePoint now) override;

 private:
  std::chrono::milliseconds timeout_;
  std::optional<TimePoint> start_;
  int step_ = 0;
};

/// Common shape of the mode procedures: check Operation enabled, set 0x6060, wait for 0x6061.
class ModeProcedure : public Procedure {
 protected:
  ModeProcedure(int8_t mode, std::chrono::milliseconds timeout) : mode_(mode), timeout_(timeout) {}
  /// Runs the common prefix; returns nullopt once 0x6061 == mode (then the subclass goes on).
  std::optional<MasterOp> Prefix(std::span<const uint8_t> last, TimePoint now);
  bool TimedOut(TimePoint now) const { return start_ && now - *start_ >= timeout_; }

  int8_t mode_;
  std::chrono::milliseconds timeout_;
  std::optional<TimePoint> start_;
  int prefix_step_ = 0;
  int step_ = 0;  // subclass steps, after the prefix
};

struct MoveParams {
  int32_t target = 0;  // increments (0x607A)
  bool relative = false;
  std::optional<uint32_t> velocity_rpm{};        // 0x6081
  std::optional<uint32_t> acceleration_rpm_s{};  // 0x6083 and 0x6084
  std::chrono::milliseconds timeout{10000};      // whole move, from the first request
  // false: done once the set-point is acknowledged and bit 4 cleared (the caller watches the
  // motion itself: tvsctl experiment, where a P controller may never reach the window).
  bool wait_target = true;
};

class MoveProcedure : public ModeProcedure {
 public:
  explicit MoveProcedure(MoveParams params);
  MasterOp Next(std::span<const uint8_t> last, TimePoint now) override;

 private:
  MoveParams params_;
  std::vector<SdoWriteOp> setup_;  // profile writes, then 0x607A, 0x0F, 0x1F
  size_t setup_done_ = 0;
  uint16_t statusword_ = 0;
};

class JogProcedure : public ModeProcedure {
 public:
  JogProcedure(int32_t velocity_rpm, std::chrono::milliseconds timeout);
  MasterOp Next(std::span<const uint8_t> last, TimePoint now) override;

 private:
  int32_t velocity_rpm_;
};

class HomeProcedure : public ModeProcedure {
 public:
  /// `method`: 0x6098 (35 = actual position on EPOS2 and here, 37 on EPOS4).
  HomeProcedure(int8_t method, std::chrono::milliseconds timeout);
  MasterOp Next(std::span<const uint8_t> last, TimePoint now) override;

 private:
  int8_t method_;
};

enum class PdoKind : uint8_t { kRpdo, kTpdo };

/// Communication and mapping record indices of PDO `n` (1..4).
constexpr uint16_t PdoCommIndex(PdoKind k, uint8_t n) {
  return static_cast<uint16_t>((k == PdoKind::kRpdo ? 0x1400 : 0x1800) + n - 1);
}
constexpr uint16_t PdoMapIndex(PdoKind k, uint8_t n) {
  return static_cast<uint16_t>((k == PdoKind::kRpdo ? 0x1600 : 0x1A00) + n - 1);
}

inline constexpr uint32_t kPdoInvalid = 0x80000000u;  // COB-ID bit 31

/// The writes of the mapping procedure for a node whose COB-ID (sub 1) currently reads
/// `cob_id`: sub1 = cob_id | bit 31; [sub2 = transmission]; map sub0 = 0; map sub1..n =
/// entries; map sub0 = n; sub1 = cob_id without bit 31 (bit 30 kept as the node had it).
std::vector<SdoWriteOp> PdoMapWrites(PdoKind kind,
                                     uint8_t n,
                                     uint32_t cob_id,
                                     std::span<const uint32_t> entries,
                                     std::optional<uint8_t> transmission);

class PdoMapProcedure : public Procedure {
 public:
  PdoMapProcedure(PdoKind kind,
                  uint8_t n,
                  std::vector<uint32_t> entries,
                  std::optional<uint8_t> transmission);
  MasterOp Next(std::span<const uint8_t> last, TimePoint now) override;

 private:
  PdoKind kind_;
  uint8_t n_;
  std::vector<uint32_t> entries_;
  std::optional<uint8_t> transmission_;
  std::vector<SdoWriteOp> writes_;
  bool read_ = false;
  size_t next_ = 0;
};

/// One object's value carried in a PDO.
struct PdoValue {
  uint16_t index = 0;
  uint8_t sub = 0;
  uint32_t raw = 0;  // little-endian, zero-extended (objects of up to 32 bits)
  friend bool operator==(const PdoValue&, const PdoValue&) = default;
};
/// Splits a PDO's payload by its mapping entries (byte-aligned, granularity 8). Entries
/// wider than 32 bits or past the frame's length are skipped; dummies too.
std::vector<PdoValue> UnpackPdo(std::span<const uint32_t> entries,
                                std::span<const uint8_t> payload);

/// "0x60410010" → "0x6041:00 16 bit".
std::string DescribeMapEntry(uint32_t entry);

/// Position-controller gain objects by device family (EPOS2 and EPOS4 Firmware Specifications).
enum class GainLayout : uint8_t {
  kTvs,    // tvs-gatewayd: 0x60FB sub1..3 P/I/D, INTEGER16 0..32767 (LM629 kp/ki/kd)
  kEpos2,  // maxon EPOS2: 0x60FB sub1..3 P/I/D, INTEGER16 0..32767
  kEpos4,  // maxon EPOS4: 0x30A1 sub1..3 P/I/D, UNSIGNED32
};
struct GainObjects {
  uint16_t index = 0;
  uint8_t size = 0;  // bytes per gain
  std::string_view family;
};
/// maxon (vendor 0x000000FB) with an EPOS4 product code (0x6150xxxx, 0x6950xxxx, 0x6552xxxx,
/// high 16 bits) → kEpos4; other maxon → kEpos2; anything else (our vendor 0) → kTvs.
GainLayout DetectGainLayout(uint32_t vendor_id, uint32_t product_code);
GainObjects GainObjectsOf(GainLayout layout);

}  // namespace tvs::tvsctl
