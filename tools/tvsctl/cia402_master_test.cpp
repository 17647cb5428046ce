#include "tools/tvsctl/cia402_master.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <deque>
#include <map>
#include <string>
#include <vector>

#include "protocol/canopen/object_dictionary.h"
#include "protocol/canopen/sdo_client.h"
#include "protocol/canopen/sdo_codec.h"
#include "protocol/canopen/sdo_server.h"
#include "protocol/result_matchers.h"

namespace tvs::tvsctl {
namespace {

namespace canopen = protocol::canopen;
using std::chrono::milliseconds;
using ::testing::ElementsAre;
using tvs::testing::IsOkAndHolds;

/// A scripted CiA 402 drive behind SDO node 5 with a fake clock. Every request is logged as
/// the frame tvsctl's SdoClient sends first for it (expedited download / upload initiate),
/// so tests compare exact can-utils frames. The drive model: controlword writes move the
/// power state like an EPOS (0x06 → RTSO, 0x07 → SO, 0x0F → OE, 0x00 → SOD, 0x80 in Fault →
/// SOD), 0x6060 is copied to 0x6061 after `mode_delay_reads` reads, a PPM set-point (bit 4
/// rising) is acknowledged at once and reached after `reach_after_reads` position reads.
class FakeDrive : public SdoExecutor {
 public:
  FakeDrive() {
    SetU16(0x6041, 0x0240);  // Switch on disabled + remote
    objects_[{0x6061, 0}] = {0};
    SetU32(0x6064, 0);
    SetU32(0x1800, 0x40000185, 1);  // TPDO1 valid, no RTR
  }

  Result<std::vector<uint8_t>, SdoAbort> Read(uint16_t index, uint8_t sub) override {
    frames.push_back(ToString(canopen::EncodeSdoRequest(
        0x605, canopen::SdoUploadInitiateReq{.index = index, .sub = sub})));
    if (silent) {
      now_ += milliseconds(1000);
      return Unexpected(SdoAbort::kTimeout);
    }
    if (index == 0x6061 && pending_mode_ && ++mode_reads_ > mode_delay_reads) {
      objects_[{0x6061, 0}] = {static_cast<uint8_t>(*pending_mode_)};
      pending_mode_.reset();
    }
    if (index == 0x6041 && moving_ && ++position_reads_ >= reach_after_reads) {
      SetU32(0x6064, static_cast<uint32_t>(target_));
      SetU16(0x6041, static_cast<uint16_t>(U16(0x6041) | kSwTargetReached));
      moving_ = false;
    }
    auto it = objects_.find({index, sub});
    if (it == objects_.end()) {
      return Unexpected(SdoAbort::kNoObject);
    }
    return it->second;
  }

  Result<void, SdoAbort> Write(uint16_t index,
                               uint8_t sub,
                               std::span<const uint8_t> data) override {
    frames.push_back(ToString(
        canopen::EncodeSdoRequest(0x605, canopen::MakeExpeditedDownload(index, sub, data))));
    objects_[{index, sub}] = std::vector<uint8_t>(data.begin(), data.end());
    if (index == 0x6040) {
      OnControlword(static_cast<uint16_t>(LoadLeValue(data)));
    } else if (index == 0x6060) {
      pending_mode_ = static_cast<int8_t>(data[0]);
      mode_reads_ = 0;
    }
    return {};
  }

  void Wait(milliseconds d) override {
    now_ += d;
    waits += 1;
  }
  TimePoint Now() override { return now_; }
  void Progress(const std::string& line) override { progress.push_back(line); }

  void SetU16(uint16_t index, uint16_t v) { objects_[{index, 0}] = {uint8_t(v), uint8_t(v >> 8)}; }
  void SetU32(uint16_t index, uint32_t v, uint8_t sub = 0) {
    objects_[{index, sub}] = {uint8_t(v), uint8_t(v >> 8), uint8_t(v >> 16), uint8_t(v >> 24)};
  }
  uint16_t U16(uint16_t index) { return static_cast<uint16_t>(LoadLeValue(objects_[{index, 0}])); }

  std::vector<std::string> frames;
  std::vector<std::string> progress;
  int waits = 0;
  bool silent = false;
  bool stuck = false;  // ignore controlwords
  int mode_delay_reads = 0;
  int reach_after_reads = 3;  // statusword reads after the set-point

 private:
  void OnControlword(uint16_t cw) {
    const Cia402State s = DecodeState(U16(0x6041));
    uint16_t sw = U16(0x6041) & 0xFF80;  // keep the upper bits
    uint16_t state_bits = U16(0x6041) & 0x7F;
    if (!stuck) {
      if (s == Cia402State::kFault && (cw & kCwFaultReset)) {
        state_bits = 0x40;
        sw &= static_cast<uint16_t>(~kSwBit12);
      } else if (s != Cia402State::kFault) {
        if ((cw & 0x82) == 0x00) {
          state_bits = 0x40;
        } else if ((cw & 0x87) == 0x06) {
          state_bits = 0x21;
        } else if ((cw & 0x8F) == 0x07 && s != Cia402State::kSwitchOnDisabled) {
          state_bits = 0x23;
        } else if ((cw & 0x8F) == 0x0F &&
                   (s == Cia402State::kSwitchedOn || s == Cia402State::kOperationEnabled)) {
          state_bits = 0x37;
        }
      }
    }
    const int8_t mode = static_cast<int8_t>(objects_[{0x6061, 0}].at(0));
    const bool rising = (cw & kCwNewSetPoint) && !(last_cw_ & kCwNewSetPoint);
    if (DecodeState(state_bits) == Cia402State::kOperationEnabled && mode == kModeHoming) {
      if (rising) {
        sw |= kSwBit12 | kSwTargetReached;  // method 35: attained at once
      }
    } else if (DecodeState(state_bits) == Cia402State::kOperationEnabled) {
      if (rising) {
        sw = static_cast<uint16_t>((sw | kSwBit12) & ~kSwTargetReached);
        const int32_t t = static_cast<int32_t>(LoadLeValue(objects_[{0x607A, 0}]));
        const int32_t pos = static_cast<int32_t>(LoadLeValue(objects_[{0x6064, 0}]));
        target_ = (cw & kCwRelative) ? pos + t : t;
        moving_ = true;
        position_reads_ = 0;
      } else if (!(cw & kCwNewSetPoint)) {
        sw = static_cast<uint16_t>(sw & ~kSwBit12);
      }
    }
    last_cw_ = cw;
    SetU16(0x6041, static_cast<uint16_t>(sw | state_bits));
  }

  std::map<std::pair<uint16_t, uint8_t>, std::vector<uint8_t>> objects_;
  TimePoint now_{};
  std::optional<int8_t> pending_mode_;
  int mode_reads_ = 0;
  int position_reads_ = 0;
  bool moving_ = false;
  int32_t target_ = 0;
  uint16_t last_cw_ = 0;
};

/// RunProcedure over the real SdoClient and SdoServer (in-memory bus, fake clock), with a
/// node whose 0x6040 write hook moves 0x6041 like a drive: the whole master path but the
/// socket.
class ClientServerExecutor : public SdoExecutor {
 public:
  static constexpr canopen::OdEntry kTable[] = {
      {.index = 0x6040,
       .name = "Controlword",
       .type = canopen::OdDataType::kUnsigned16,
       .access = canopen::OdAccess::kRw},
      {.index = 0x6041,
       .name = "Statusword",
       .type = canopen::OdDataType::kUnsigned16,
       .default_value = 0x0240},
  };

  ClientServerExecutor()
      : od_(canopen::ObjectDictionary::Build({kTable}).value()),
        server_(od_,
                canopen::SdoServerConfig{.node_id = 5},
                [this](const protocol::CanFrame& f) { queue_.push_back(f); }),
        client_(canopen::SdoClientConfig{.node_id = 5},
                [this](const protocol::CanFrame& f) { queue_.push_back(f); }) {
    od_.SetWriteHook(0x6040, 0, [this](const canopen::OdEntry&, std::span<const uint8_t> v) {
      const uint16_t cw = static_cast<uint16_t>(LoadLeValue(v));
      const uint16_t sw = cw == 0x0006   ? 0x0221
                          : cw == 0x0007 ? 0x0223
                          : cw == 0x000F ? 0x0237
                                         : 0x0240;
      od_.Set<uint16_t>(0x6041, 0, sw);
      return Result<void, SdoAbort>();
    });
  }

  Result<std::vector<uint8_t>, SdoAbort> Read(uint16_t index, uint8_t sub) override {
    client_.StartUpload(index, sub, now_);
    return Pump();
  }
  Result<void, SdoAbort> Write(uint16_t index,
                               uint8_t sub,
                               std::span<const uint8_t> data) override {
    client_.StartDownload(index, sub, data, now_);
    auto r = Pump();
    if (!r.has_value()) {
      return Unexpected(r.error());
    }
    return {};
  }
  void Wait(milliseconds d) override { now_ += d; }
  TimePoint Now() override { return now_; }

  std::vector<std::string> log;

 private:
  canopen::SdoTransferResult Pump() {
    while (!queue_.empty()) {
      const protocol::CanFrame f = queue_.front();
      queue_.pop_front();
      log.push_back(ToString(f));
      if (!server_.OnFrame(f, now_)) {
        client_.OnFrame(f, now_);
      }
    }
    return client_.TakeResult().value();
  }

  canopen::ObjectDictionary od_;
  canopen::SdoServer server_;
  canopen::SdoClient client_;
  std::deque<protocol::CanFrame> queue_;
  TimePoint now_{};
};

TEST(EnableProcedure, OverSdoClientAndServer_ExactFramesBothWays) {
  ClientServerExecutor exec;
  EnableProcedure p(Cia402State::kOperationEnabled, milliseconds(2000));
  EXPECT_THAT(RunProcedure(p, exec), IsOkAndHolds("Operation enabled (statusword 0x0237)"));
  EXPECT_THAT(exec.log,
              ElementsAre("605#4041600000000000",
                          "585#4B41600040020000",  // 0x0240
                          "605#2B40600006000000",
                          "585#6040600000000000",
                          "605#4041600000000000",
                          "585#4B41600021020000",  // 0x0221
                          "605#2B40600007000000",
                          "585#6040600000000000",
                          "605#4041600000000000",
                          "585#4B41600023020000",  // 0x0223
                          "605#2B4060000F000000",
                          "585#6040600000000000",
                          "605#4041600000000000",
                          "585#4B41600037020000"));  // 0x0237
}

TEST(JogProcedure, OverSdoClientAndServer_MissingModeObject_ReportsAbortExit4) {
  ClientServerExecutor exec;
  const std::vector<uint8_t> enable = {0x0F, 0x00};
  ASSERT_TRUE(exec.Write(0x6040, 0, enable).has_value());  // now Operation enabled
  exec.log.clear();
  JogProcedure jog(10, milliseconds(100));
  auto r = RunProcedure(jog, exec);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(ExitCode(r.error()), 4);
  EXPECT_EQ(Describe(r.error(), milliseconds(1000)),
            "SDO abort 0x06020000: Object does not exist in the object dictionary");
  EXPECT_THAT(exec.log,
              ElementsAre("605#4041600000000000",
                          "585#4B41600037020000",
                          "605#2F60600003000000",  // 0x6060 = 3
                          "585#8060600000000206"));
}

TEST(EnableProcedure, FromSwitchOnDisabled_WritesShutdownSwitchOnEnable) {
  FakeDrive drive;
  EnableProcedure p(Cia402State::kOperationEnabled, milliseconds(2000));
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("Operation enabled (statusword 0x0237)"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#4041600000000000",    // read statusword: 0x0240
                          "605#2B40600006000000",    // shutdown
                          "605#4041600000000000",    // 0x0221
                          "605#2B40600007000000",    // switch on
                          "605#4041600000000000",    // 0x0223
                          "605#2B4060000F000000",    // enable operation
                          "605#4041600000000000"));  // 0x0237
  EXPECT_THAT(drive.progress,
              ElementsAre("Switch on disabled -> controlword 0x0006",
                          "Ready to switch on -> controlword 0x0007",
                          "Switched on -> controlword 0x000F"));
}

TEST(EnableProcedure, AlreadyEnabled_OnlyReads) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0237);
  EnableProcedure p(Cia402State::kOperationEnabled, milliseconds(2000));
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("Operation enabled (statusword 0x0237)"));
  EXPECT_THAT(drive.frames, ElementsAre("605#4041600000000000"));
}

TEST(EnableProcedure, Disable_FromOperationEnabled_WritesDisableVoltage) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0237);
  EnableProcedure p(Cia402State::kSwitchOnDisabled, milliseconds(2000));
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("Switch on disabled (statusword 0x0240)"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#4041600000000000", "605#2B40600000000000", "605#4041600000000000"));
}

TEST(EnableProcedure, InFault_FailsWithHint) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0208);
  EnableProcedure p(Cia402State::kOperationEnabled, milliseconds(2000));
  auto r = RunProcedure(p, drive);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(ExitCode(r.error()), 5);
  EXPECT_EQ(Describe(r.error(), milliseconds(1000)),
            "drive reports Fault (statusword 0x0208); see tvsctl status, then tvsctl fault-reset");
}

TEST(EnableProcedure, DriveIgnoresControlword_TimesOutWithState) {
  FakeDrive drive;
  drive.stuck = true;
  EnableProcedure p(Cia402State::kOperationEnabled, milliseconds(100));
  auto r = RunProcedure(p, drive);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(Describe(r.error(), milliseconds(1000)),
            "did not reach Operation enabled within 100 ms (state Switch on disabled, statusword "
            "0x0240)");
  EXPECT_EQ(drive.waits, 10);  // polled every 10 ms, controlword written once
}

TEST(EnableProcedure, NoAnswer_ReportsUploadTimeout) {
  FakeDrive drive;
  drive.silent = true;
  EnableProcedure p(Cia402State::kOperationEnabled, milliseconds(2000));
  auto r = RunProcedure(p, drive);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(ExitCode(r.error()), 3);
  EXPECT_EQ(Describe(r.error(), milliseconds(1000)),
            "no answer to SDO upload 0x6041:00 within 1000 ms");
}

TEST(MasterError, Abort_DescribesCodeAndExit4) {
  const MasterError e{.kind = MasterError::Kind::kAbort,
                      .upload = true,
                      .index = 0x9999,
                      .sub = 0,
                      .code = SdoAbort::kNoObject};
  EXPECT_EQ(Describe(e, milliseconds(1000)),
            "SDO abort 0x06020000: Object does not exist in the object dictionary");
  EXPECT_EQ(ExitCode(e), 4);
}

TEST(MasterError, DownloadTimeout_NamesDownload) {
  const MasterError e{.kind = MasterError::Kind::kNoAnswer,
                      .upload = false,
                      .index = 0x6040,
                      .sub = 0,
                      .code = SdoAbort::kTimeout};
  EXPECT_EQ(Describe(e, milliseconds(250)), "no answer to SDO download 0x6040:00 within 250 ms");
}

TEST(FaultResetProcedure, WritesZeroThenFaultResetEdge) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0208);
  FaultResetProcedure p(milliseconds(500));
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("Switch on disabled (statusword 0x0240)"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#2B40600000000000", "605#2B40600080000000", "605#4041600000000000"));
}

TEST(NextControlword, Paths) {
  using S = Cia402State;
  EXPECT_EQ(NextControlword(S::kSwitchOnDisabled, S::kOperationEnabled), 0x0006);
  EXPECT_EQ(NextControlword(S::kReadyToSwitchOn, S::kOperationEnabled), 0x0007);
  EXPECT_EQ(NextControlword(S::kSwitchedOn, S::kOperationEnabled), 0x000F);
  EXPECT_EQ(NextControlword(S::kQuickStopActive, S::kOperationEnabled), 0x0000);
  EXPECT_EQ(NextControlword(S::kOperationEnabled, S::kSwitchOnDisabled), 0x0000);
  EXPECT_EQ(NextControlword(S::kOperationEnabled, S::kOperationEnabled), std::nullopt);
  EXPECT_EQ(NextControlword(S::kFault, S::kOperationEnabled), std::nullopt);
  EXPECT_EQ(NextControlword(S::kNotReadyToSwitchOn, S::kOperationEnabled), std::nullopt);
  EXPECT_EQ(NextControlword(S::kSwitchOnDisabled, S::kSwitchOnDisabled), std::nullopt);
}

TEST(MoveProcedure, Absolute_ExactSequenceAndProgress) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0237);
  drive.mode_delay_reads = 1;  // 0x6061 follows on the second read
  MoveProcedure p(MoveParams{.target = 4096,
                             .velocity_rpm = 1000,
                             .acceleration_rpm_s = 10000,
                             .timeout = milliseconds(5000)});
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("target reached: position 4096"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#4041600000000000",  // statusword: operation enabled
                          "605#2F60600001000000",  // 0x6060 = 1
                          "605#4061600000000000",  // 0x6061 = 0 (not yet)
                          "605#4061600000000000",  // 0x6061 = 1
                          "605#23816000E8030000",  // 0x6081 = 1000 rpm
                          "605#2383600010270000",  // 0x6083 = 10000 rpm/s
                          "605#2384600010270000",  // 0x6084
                          "605#237A600000100000",  // 0x607A = 4096
                          "605#2B4060000F000000",  // controlword 0x000F
                          "605#2B4060001F000000",  // 0x001F: new set-point
                          "605#4041600000000000",  // bit 12 set
                          "605#2B4060000F000000",  // clear bit 4
                          "605#4041600000000000",
                          "605#4064600000000000",  // position 0
                          "605#4041600000000000",
                          "605#4064600000000000"));  // 4096, bit 10
  EXPECT_THAT(drive.progress,
              ElementsAre("position 0 target 4096 statusword 0x0237",
                          "position 4096 target 4096 statusword 0x0637"));
}

TEST(MoveProcedure, Relative_SetsBit6) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0237);
  drive.SetU32(0x6064, 100);
  MoveProcedure p(MoveParams{.target = -50, .relative = true});
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("target reached: position 50"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#4041600000000000",
                          "605#2F60600001000000",
                          "605#4061600000000000",
                          "605#237A6000CEFFFFFF",  // -50
                          "605#2B4060004F000000",  // 0x004F
                          "605#2B4060005F000000",  // 0x005F
                          "605#4041600000000000",
                          "605#2B4060004F000000",
                          "605#4041600000000000",
                          "605#4064600000000000",
                          "605#4041600000000000",
                          "605#4064600000000000"));
}

TEST(MoveProcedure, NoWaitTarget_DoneAfterAcknowledge) {
  // tvsctl experiment watches the motion itself: the procedure ends once bit 4 is cleared.
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0237);
  drive.reach_after_reads = 1000000;
  MoveProcedure p(MoveParams{.target = 57, .wait_target = false});
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("set-point acknowledged: target 57"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#4041600000000000",
                          "605#2F60600001000000",
                          "605#4061600000000000",
                          "605#237A600039000000",  // 57
                          "605#2B4060000F000000",
                          "605#2B4060001F000000",
                          "605#4041600000000000",
                          "605#2B4060000F000000"));
}

TEST(MoveProcedure, NotEnabled_FailsBeforeWriting) {
  FakeDrive drive;
  MoveProcedure p(MoveParams{.target = 10});
  auto r = RunProcedure(p, drive);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(Describe(r.error(), milliseconds(1000)),
            "drive is Switch on disabled (statusword 0x0240), not Operation enabled; run tvsctl "
            "enable first");
  EXPECT_THAT(drive.frames, ElementsAre("605#4041600000000000"));
}

TEST(MoveProcedure, TargetNeverReached_TimesOut) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0237);
  drive.reach_after_reads = 1000000;
  MoveProcedure p(MoveParams{.target = 10, .timeout = milliseconds(50)});
  auto r = RunProcedure(p, drive);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(ExitCode(r.error()), 5);
  EXPECT_EQ(Describe(r.error(), milliseconds(1000)),
            "target 10 not reached within 50 ms (position 0, statusword 0x0237)");
}

TEST(JogProcedure, SetsProfileVelocityAndEnables) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x0237);
  JogProcedure p(-300, milliseconds(500));
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("target velocity -300 rpm"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#4041600000000000",
                          "605#2F60600003000000",
                          "605#4061600000000000",
                          "605#23FF6000D4FEFFFF",
                          "605#2B4060000F000000"));
}

TEST(HomeProcedure, Method35_StartsAndWaitsForDone) {
  FakeDrive drive;
  drive.SetU16(0x6041, 0x1637);  // already attained + reached after the start
  HomeProcedure p(35, milliseconds(500));
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("homing done (method 35)"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#4041600000000000",
                          "605#2F60600006000000",
                          "605#4061600000000000",
                          "605#2F98600023000000",
                          "605#2B4060000F000000",
                          "605#2B4060001F000000",
                          "605#4041600000000000",
                          "605#2B4060000F000000"));
}

TEST(PdoMapWrites, Tpdo1_StatuswordAndPosition_ExactFrames) {
  const uint32_t entries[] = {0x60410010, 0x60640020};
  std::vector<std::string> frames;
  for (const SdoWriteOp& w : PdoMapWrites(PdoKind::kTpdo, 1, 0x40000185, entries, 255)) {
    frames.push_back(ToString(
        canopen::EncodeSdoRequest(0x605, canopen::MakeExpeditedDownload(w.index, w.sub, w.data))));
  }
  EXPECT_THAT(frames,
              ElementsAre("605#23001801850100C0",    // COB-ID | bit 31: invalid
                          "605#2F001802FF000000",    // transmission type 255
                          "605#2F001A0000000000",    // mapping sub0 = 0
                          "605#23001A0110004160",    // 0x6041:00 16 bit
                          "605#23001A0220006460",    // 0x6064:00 32 bit
                          "605#2F001A0002000000",    // sub0 = 2
                          "605#2300180185010040"));  // valid again, bit 30 kept
}

TEST(PdoMapProcedure, ReadsCobIdThenWrites) {
  FakeDrive drive;
  drive.SetU32(0x1400, 0x80000205, 1);  // RPDO1 invalid
  PdoMapProcedure p(PdoKind::kRpdo, 1, {0x60400010}, std::nullopt);
  EXPECT_THAT(RunProcedure(p, drive), IsOkAndHolds("RPDO1 mapped: 0x6040:00 16 bit"));
  EXPECT_THAT(drive.frames,
              ElementsAre("605#4000140100000000",
                          "605#2300140105020080",  // invalid (already was)
                          "605#2F00160000000000",
                          "605#2300160110004060",
                          "605#2F00160001000000",
                          "605#2300140105020000"));  // valid
}

TEST(UnpackPdo, StatuswordModeAndPosition) {
  const uint32_t entries[] = {0x60410010, 0x60610008, 0x60640020};
  const uint8_t payload[] = {0x37, 0x06, 0x01, 0x00, 0x10, 0x00, 0x00};
  EXPECT_THAT(
      UnpackPdo(entries, payload),
      ElementsAre(
          PdoValue{0x6041, 0, 0x0637}, PdoValue{0x6061, 0, 0x01}, PdoValue{0x6064, 0, 0x1000}));
}

TEST(UnpackPdo, ShortFrameAndDummy_Skipped) {
  const uint32_t entries[] = {0x00050008, 0x60410010, 0x60640020};
  const uint8_t payload[] = {0xFF, 0x37, 0x02, 0x00};
  EXPECT_THAT(UnpackPdo(entries, payload), ElementsAre(PdoValue{0x6041, 0, 0x0237}));
}

TEST(DescribeMapEntry, Format) { EXPECT_EQ(DescribeMapEntry(0x607A0020), "0x607A:00 32 bit"); }

TEST(Gains, DetectLayout_FromIdentity) {
  EXPECT_EQ(DetectGainLayout(0x00000000, 0x00000629), GainLayout::kTvs);
  EXPECT_EQ(DetectGainLayout(0x000000FB, 0x62200000), GainLayout::kEpos2);
  EXPECT_EQ(DetectGainLayout(0x000000FB, 0x61500000), GainLayout::kEpos4);
  EXPECT_EQ(DetectGainLayout(0x000000FB, 0x69500000), GainLayout::kEpos4);
  EXPECT_EQ(GainObjectsOf(GainLayout::kEpos4).index, 0x30A1);
  EXPECT_EQ(GainObjectsOf(GainLayout::kEpos4).size, 4);
  EXPECT_EQ(GainObjectsOf(GainLayout::kEpos2).index, 0x60FB);
  EXPECT_EQ(GainObjectsOf(GainLayout::kTvs).index, 0x60FB);
}

}  // namespace
}  // namespace tvs::tvsctl
