// Lm629Driver: the host-side LM629 driver over an abstract Lm629Port (LM629 datasheet:
// busy bit, reset p14, commands p16-24; docs/lm629.md). Every operation is built as a
// BusBatch by lm629/operations.h and run by Execute(), so what runs locally is exactly what
// the link would ship to the Arduino. No clocks, no I/O of its own: poll counts bound every
// wait (time is the port's business).
#pragma once

#include <cstdint>

#include "lm629/bus_ops.h"
#include "lm629/commands.h"
#include "lm629/error.h"
#include "lm629/operations.h"
#include "lm629/port.h"
#include "protocol/result.h"

namespace tvs::lm629 {

struct DriverConfig {
  /// Status reads per busy wait before kBusyTimeout (>= 1). The datasheet's busy time is
  /// <= 100 us; slgrobotics polls ~150 times at 1 us, MEN 5000 times.
  uint32_t busy_poll_limit = 150;
  /// Status reads waiting for 84h/C4h after RESET (reset completes in < 1.5 ms).
  uint32_t reset_poll_limit = 1500;
  /// RESET + check attempts before kResetFailed (datasheet/AN-693: "reset again").
  uint32_t reset_attempts = 3;
  ChipVariant chip = ChipVariant::kLm629;
};

class Lm629Driver {
 public:
  /// `port` must outlive the driver. Limits of 0 are treated as 1.
  explicit Lm629Driver(Lm629Port& port, const DriverConfig& config = {});

  /// Runs `batch` over the port: writes and reads as listed, each kWaitNotBusy polling up
  /// to busy_poll_limit times, each kWaitReset up to reset_poll_limit times.
  /// @returns the bytes read (kReadData/kReadStatus, in order), or
  ///   kBusyTimeout  a busy wait ran out (the rest of the batch is not run),
  ///   kResetFailed  a reset wait ran out,
  ///   kLinkError    (or any other error) passed through from the port.
  Result<BusReply, Lm629Error> Execute(const BusBatch& batch);

  /// Software RESET and the datasheet's reset check: after RESET the status must reach
  /// 84h or C4h; then RSTI 0000h; then it must read 80h or C0h. Retries up to
  /// reset_attempts times on a failed check or busy timeout. Success marks the driver
  /// initialized. @returns kResetFailed when every attempt failed, kLinkError at once on
  /// a port failure.
  Result<void, Lm629Error> Reset();
  /// True after a successful Reset(). Every write operation below except Reset() returns
  /// kNotInitialized before that; reads are always allowed (diagnostics).
  bool initialized() const { return initialized_; }

  // ---- Writes. Each returns kNotInitialized (see above), kOutOfRange for a value outside
  // the chip's range (nothing is sent), or an Execute() error.

  Result<void, Lm629Error> MaskInterrupts(InterruptSet enabled);    // MSKI
  Result<void, Lm629Error> ResetInterrupts(InterruptSet to_clear);  // RSTI
  Result<void, Lm629Error> LoadPositionErrorThreshold(uint16_t threshold_counts,
                                                      OnPositionError action);  // LPEI/LPES
  Result<void, Lm629Error> LoadFilter(const FilterParams& params);              // LFIL
  Result<void, Lm629Error> UpdateFilter();                                      // UDF
  Result<void, Lm629Error> LoadAndUpdateFilter(const FilterParams& params);     // LFIL + UDF
  Result<void, Lm629Error> LoadTrajectory(const TrajectoryParams& params);      // LTRJ
  /// STT, then a status read: kCommandError if the chip flagged it (e.g. STT during motion
  /// after an acceleration change). Clear an earlier command error with RSTI first.
  Result<void, Lm629Error> StartMotion();
  /// LTRJ + STT (+ command error check), the general form.
  Result<void, Lm629Error> LoadAndStart(const TrajectoryParams& params);
  /// Position mode: LTRJ (A, V, P; P absolute or relative) + STT.
  Result<void, Lm629Error> MoveTo(uint32_t acceleration_word,
                                  uint32_t velocity_word,
                                  int32_t position_counts,
                                  Reference reference);
  /// Velocity mode: LTRJ (A, V, direction) + STT.
  Result<void, Lm629Error> RunVelocity(uint32_t acceleration_word,
                                       uint32_t velocity_word,
                                       Direction direction);
  /// LTRJ with only the stop bit + STT. kInvalidArgument for StopMode::kNone.
  Result<void, Lm629Error> Stop(StopMode mode);
  Result<void, Lm629Error> SetBreakpoint(int32_t position_counts, Reference reference);  // SBP*
  Result<void, Lm629Error> ArmIndexCapture();                                            // SIP
  Result<void, Lm629Error> DefineHome();                                                 // DFH
  /// PORT8 / PORT12; kInvalidArgument for PORT12 on an LM629 (operations.h OutputPort).
  Result<void, Lm629Error> SelectOutputPort(OutputPort port);

  // ---- Reads (typed). Errors: Execute() errors, kProtocolError on a short reply.

  Result<StatusByte, Lm629Error> ReadStatus();        // RDSTAT (no busy wait)
  Result<Signals, Lm629Error> ReadSignals();          // RDSIGS
  Result<int32_t, Lm629Error> ReadIndexPosition();    // RDIP, counts
  Result<int32_t, Lm629Error> ReadDesiredPosition();  // RDDP, counts
  Result<int32_t, Lm629Error> ReadRealPosition();     // RDRP, counts
  Result<int32_t, Lm629Error> ReadDesiredVelocity();  // RDDV, signed 16.16 counts/sample
  Result<int16_t, Lm629Error> ReadRealVelocity();     // RDRV, counts/sample
  Result<int16_t, Lm629Error> ReadIntegrationSum();   // RDSUM

 private:
  Result<void, Lm629Error> WaitStatus(uint8_t mask,
                                      uint8_t value,
                                      uint32_t limit,
                                      Lm629Error on_timeout);
  Result<void, Lm629Error> RunWrite(const Result<BusBatch, Lm629Error>& batch);
  Result<void, Lm629Error> RunStart(const Result<BusBatch, Lm629Error>& batch);

  Lm629Port& port_;
  DriverConfig config_;
  bool initialized_ = false;
};

}  // namespace tvs::lm629
