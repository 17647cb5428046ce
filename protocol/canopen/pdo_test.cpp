#include "protocol/canopen/pdo.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <string>

#include "protocol/bytes.h"
#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using std::chrono::microseconds;
using std::chrono::milliseconds;
using ::testing::ElementsAre;
using ::testing::IsEmpty;
using ::tvs::testing::IsError;
using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

constexpr OdEntry kApp[] = {
    {.index = 0x6040,
     .name = "Controlword",
     .type = OdDataType::kUnsigned16,
     .access = OdAccess::kRww,
     .pdo_mappable = true},
    {.index = 0x6041,
     .name = "Statusword",
     .type = OdDataType::kUnsigned16,
     .access = OdAccess::kRo,
     .pdo_mappable = true},
    {.index = 0x6060,
     .name = "Modes of operation",
     .type = OdDataType::kInteger8,
     .access = OdAccess::kRw,
     .pdo_mappable = true},
    {.index = 0x6061,
     .name = "Modes of operation display",
     .type = OdDataType::kInteger8,
     .access = OdAccess::kRo},
    {.index = 0x6064,
     .name = "Position actual value",
     .type = OdDataType::kInteger32,
     .access = OdAccess::kRo,
     .pdo_mappable = true},
    {.index = 0x607A,
     .name = "Target position",
     .type = OdDataType::kInteger32,
     .access = OdAccess::kRw,
     .pdo_mappable = true},
};

TimePoint At(int ms) { return TimePoint{} + milliseconds(ms); }
CanFrame Frame(const char* text) { return ParseCanFrame(text).value(); }

std::string Join(const std::vector<CanFrame>& frames) {
  std::string s;
  for (const CanFrame& f : frames)
    s += (s.empty() ? "" : " ") + ToString(f);
  return s;
}

class PdoTest : public ::testing::Test {
 protected:
  PdoTest() : od_(ObjectDictionary::Build({PdoParameterEntries(), kApp}, 5).value()), engine_(od_) {
    SetPdoDefaults(od_, {}, {});
    engine_.InstallWriteHooks([this] { return now_; });
    engine_.LoadFromDictionary(now_);
  }
  Result<void, SdoAbort> W(uint16_t index, uint8_t sub, uint32_t value) {
    const OdEntry* e = od_.Find(index, sub);
    uint8_t b[4];
    StoreLe32(b, value);
    return od_.Write(index, sub, std::span<const uint8_t>(b, FixedSize(e->type)));
  }
  // The CiA 301 dynamic mapping procedure, as python-canopen's PdoMap.save() does it.
  void Map(uint16_t comm, uint32_t cob_id, uint8_t type, std::vector<uint32_t> entries) {
    const uint16_t map = static_cast<uint16_t>(comm + 0x200);
    ASSERT_THAT(W(comm, 1, cob_id | kPdoCobIdInvalid), IsOk());
    ASSERT_THAT(W(comm, 2, type), IsOk());
    ASSERT_THAT(W(map, 0, 0), IsOk());
    for (uint8_t i = 0; i < entries.size(); ++i)
      ASSERT_THAT(W(map, i + 1, entries[i]), IsOk());
    ASSERT_THAT(W(map, 0, static_cast<uint32_t>(entries.size())), IsOk());
    ASSERT_THAT(W(comm, 1, cob_id), IsOk());
  }

  TimePoint now_ = At(0);
  ObjectDictionary od_;
  PdoEngine engine_;
  std::vector<CanFrame> out_;
};

TEST(PdoCodec, MapEntry_EncodeDecode) {
  EXPECT_EQ((PdoMapEntry{0x6040, 0, 16}).Encode(), 0x60400010u);
  EXPECT_EQ(PdoMapEntry::Decode(0x607A0020), (PdoMapEntry{0x607A, 0, 32}));
  EXPECT_TRUE(PdoMapEntry::Decode(0x00050008).is_dummy());
}

TEST_F(PdoTest, Defaults_PredefinedConnectionSetInvalid) {
  EXPECT_EQ(od_.Get<uint32_t>(0x1400, 1), 0x80000205u);
  EXPECT_EQ(od_.Get<uint32_t>(0x1403, 1), 0x80000505u);
  EXPECT_EQ(od_.Get<uint32_t>(0x1800, 1), 0x80000185u);
  EXPECT_EQ(od_.Get<uint32_t>(0x1803, 1), 0x80000485u);
  EXPECT_EQ(od_.Get<uint8_t>(0x1A00, 0), 0);
  EXPECT_FALSE(engine_.tpdo_comm(0).valid());
}

TEST_F(PdoTest, Pack_StatuswordAndPosition_GoldenFrame) {
  od_.Set<uint16_t>(0x6041, 0, 0x0637);
  od_.Set<int32_t>(0x6064, 0, -2);
  PdoMapping m{2, {0x60410010, 0x60640020}};
  EXPECT_THAT(PackPdo(od_, m, 0x185), IsOkAndHolds(Frame("185#3706FEFFFFFF")));
}

TEST_F(PdoTest, Unpack_ControlwordAndTarget_WritesObjects) {
  PdoMapping m{3, {0x60400010, 0x00050008, 0x607A0020}};
  const CanFrame f = Frame("205#0F00AA10270000");
  EXPECT_THAT(UnpackPdo(od_, m, std::span<const uint8_t>(f.data.data(), 7)), IsOk());
  EXPECT_EQ(od_.Get<uint16_t>(0x6040, 0), 0x000F);
  EXPECT_EQ(od_.Get<int32_t>(0x607A, 0), 10000);
}

TEST_F(PdoTest, CheckMapEntry_WrongObjects_NotMappable) {
  // Not mappable, wrong direction, wrong length, missing, dummy in a TPDO.
  EXPECT_THAT(CheckMapEntry(od_, 0x60610008, PdoDirection::kTransmit),
              IsError(SdoAbort::kNotMappable));
  EXPECT_THAT(CheckMapEntry(od_, 0x60400010, PdoDirection::kTransmit),
              IsError(SdoAbort::kNotMappable));
  EXPECT_THAT(CheckMapEntry(od_, 0x60410010, PdoDirection::kReceive),
              IsError(SdoAbort::kNotMappable));
  EXPECT_THAT(CheckMapEntry(od_, 0x60410008, PdoDirection::kTransmit),
              IsError(SdoAbort::kNotMappable));
  EXPECT_THAT(CheckMapEntry(od_, 0x5FFF0008, PdoDirection::kTransmit),
              IsError(SdoAbort::kNotMappable));
  EXPECT_THAT(CheckMapEntry(od_, 0x00050008, PdoDirection::kTransmit),
              IsError(SdoAbort::kNotMappable));
  EXPECT_THAT(CheckMapEntry(od_, 0x00050008, PdoDirection::kReceive), IsOk());
}

TEST_F(PdoTest, MappingProcedure_RulesOfCiA301) {
  // Sub 0 = 0 first; entries while sub 0 != 0 or while valid are refused.
  ASSERT_THAT(W(0x1A00, 0, 0), IsOk());
  ASSERT_THAT(W(0x1A00, 1, 0x60410010), IsOk());
  ASSERT_THAT(W(0x1A00, 2, 0x60640020), IsOk());
  EXPECT_THAT(W(0x1A00, 3, 0x60610008), IsError(SdoAbort::kNotMappable));
  ASSERT_THAT(W(0x1A00, 0, 2), IsOk());
  EXPECT_THAT(W(0x1A00, 3, 0x607A0020), IsError(SdoAbort::kDeviceState));
  ASSERT_THAT(W(0x1800, 1, 0x00000185), IsOk());
  EXPECT_THAT(W(0x1A00, 0, 0), IsError(SdoAbort::kDeviceState));
  // A valid PDO's CAN-ID cannot change; set bit 31 first.
  EXPECT_THAT(W(0x1800, 1, 0x00000186), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(W(0x1800, 3, 10), IsError(SdoAbort::kInvalidValue));
  ASSERT_THAT(W(0x1800, 1, 0x80000185), IsOk());
  EXPECT_THAT(W(0x1A00, 0, 0), IsOk());
  // Too long: 4 x 32 bits.
  for (uint8_t i = 1; i <= 3; ++i)
    ASSERT_THAT(W(0x1A00, i, 0x60640020), IsOk());
  EXPECT_THAT(W(0x1A00, 0, 3), IsError(SdoAbort::kPdoLength));
  EXPECT_THAT(W(0x1A00, 0, 9), IsError(SdoAbort::kValueTooHigh));
  // No mapped objects / restricted CAN-ID: cannot be enabled.
  EXPECT_THAT(W(0x1800, 1, 0x00000185), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(W(0x1800, 2, 245), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(W(0x1400, 2, 253), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(W(0x1800, 1, 0x20000185), IsError(SdoAbort::kInvalidValue));
}

TEST_F(PdoTest, RestrictedCanId_Refused) {
  ASSERT_THAT(W(0x1A00, 1, 0x60410010), IsOk());
  ASSERT_THAT(W(0x1A00, 0, 1), IsOk());
  EXPECT_THAT(W(0x1800, 1, 0x00000705), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(W(0x1800, 1, 0x40000185), IsOk());
}

TEST_F(PdoTest, EventDriven_InhibitTimeDelaysSecondChange) {
  Map(0x1800, 0x185, 255, {0x60410010});
  ASSERT_THAT(W(0x1800, 1, 0x80000185), IsOk());
  ASSERT_THAT(W(0x1800, 3, 100), IsOk());  // 10 ms
  ASSERT_THAT(W(0x1800, 1, 0x00000185), IsOk());
  od_.Set<uint16_t>(0x6041, 0, 0x0040);
  engine_.NotifyChanged(0x6041, 0);
  engine_.Tick(At(0), out_);
  EXPECT_EQ(Join(out_), "185#4000");
  out_.clear();
  od_.Set<uint16_t>(0x6041, 0, 0x0021);
  engine_.NotifyChanged(0x6041, 0);
  engine_.Tick(At(5), out_);
  EXPECT_EQ(Join(out_), "");
  EXPECT_EQ(engine_.NextDeadline(), At(10));
  od_.Set<uint16_t>(0x6041, 0, 0x0023);  // sampled when sent, not when changed
  engine_.Tick(At(10), out_);
  EXPECT_EQ(Join(out_), "185#2300");
  EXPECT_EQ(engine_.NextDeadline(), TimePoint::max());
}

TEST_F(PdoTest, EventTimer_SendsPeriodically) {
  Map(0x1801, 0x285, 255, {0x60640020});
  ASSERT_THAT(W(0x1801, 5, 50), IsOk());
  EXPECT_EQ(engine_.NextDeadline(), At(50));
  engine_.Tick(At(50), out_);
  EXPECT_EQ(Join(out_), "285#00000000");
  EXPECT_EQ(engine_.NextDeadline(), At(100));
}

TEST_F(PdoTest, SyncTypes_CyclicEveryNthAndAcyclicOnEvent) {
  Map(0x1800, 0x185, 2, {0x60410010});
  Map(0x1801, 0x285, 0, {0x60640020});
  engine_.OnSync(std::nullopt, At(0), out_);
  EXPECT_EQ(Join(out_), "185#0000");
  out_.clear();
  engine_.OnSync(std::nullopt, At(1), out_);
  EXPECT_EQ(Join(out_), "");
  od_.Set<int32_t>(0x6064, 0, 0x01020304);
  engine_.NotifyChanged(0x6064, 0);
  engine_.OnSync(std::nullopt, At(2), out_);
  EXPECT_EQ(Join(out_), "185#0000 285#04030201");
  out_.clear();
  engine_.OnSync(std::nullopt, At(3), out_);
  EXPECT_EQ(Join(out_), "");
}

TEST_F(PdoTest, SyncStartValue_WaitsForCounter) {
  ASSERT_THAT(W(0x1800, 6, 3), IsOk());
  Map(0x1800, 0x185, 1, {0x60410010});
  engine_.OnSync(1, At(0), out_);
  engine_.OnSync(2, At(1), out_);
  EXPECT_EQ(Join(out_), "");
  engine_.OnSync(3, At(2), out_);
  engine_.OnSync(4, At(3), out_);
  EXPECT_EQ(Join(out_), "185#0000 185#0000");
}

TEST_F(PdoTest, Rtr_AnsweredOnlyWhenAllowed) {
  Map(0x1800, 0x185, 253, {0x60410010});
  od_.Set<uint16_t>(0x6041, 0, 0x0237);
  EXPECT_TRUE(engine_.OnRemoteRequest(Frame("185#R2"), At(0), out_));
  EXPECT_EQ(Join(out_), "185#3702");
  out_.clear();
  Map(0x1800, 0x40000185, 253, {0x60410010});
  EXPECT_FALSE(engine_.OnRemoteRequest(Frame("185#R2"), At(0), out_));
  EXPECT_EQ(Join(out_), "");
}

TEST_F(PdoTest, Rpdo_EventDrivenAppliedShortDroppedSyncBuffered) {
  Map(0x1400, 0x205, 255, {0x60400010, 0x60600008});
  EXPECT_EQ(engine_.OnFrame(Frame("205#0F00"), At(0)), RpdoOutcome::kTooShort);
  EXPECT_EQ(od_.Get<uint16_t>(0x6040, 0), 0);
  EXPECT_EQ(engine_.OnFrame(Frame("205#0F0001"), At(0)), RpdoOutcome::kApplied);
  EXPECT_EQ(od_.Get<uint16_t>(0x6040, 0), 0x000F);
  EXPECT_EQ(od_.Get<int8_t>(0x6060, 0), 1);
  EXPECT_EQ(engine_.OnFrame(Frame("205#0600FF00"), At(0)), RpdoOutcome::kTooLong);
  EXPECT_EQ(od_.Get<int8_t>(0x6060, 0), -1);
  EXPECT_EQ(engine_.OnFrame(Frame("305#0600FF"), At(0)), RpdoOutcome::kNotRpdo);

  Map(0x1401, 0x305, 1, {0x607A0020});
  EXPECT_EQ(engine_.OnFrame(Frame("305#E8030000"), At(0)), RpdoOutcome::kBuffered);
  EXPECT_EQ(od_.Get<int32_t>(0x607A, 0), 0);
  engine_.OnSync(std::nullopt, At(1), out_);
  EXPECT_EQ(od_.Get<int32_t>(0x607A, 0), 1000);
}

TEST_F(PdoTest, LoadFromDictionary_StaleMappingLoadsInvalid) {
  od_.Set<uint8_t>(0x1A00, 0, 1);
  od_.Set<uint32_t>(0x1A00, 1, 0x5FFF0010);  // no such object (any more)
  od_.Set<uint32_t>(0x1800, 1, 0x00000185);
  engine_.LoadFromDictionary(At(0));
  EXPECT_FALSE(engine_.tpdo_comm(0).valid());
  EXPECT_EQ(od_.Get<uint32_t>(0x1800, 1), 0x80000185u);
}

TEST_F(PdoTest, Rpdo_WritesThroughHooks_RefusalReported) {
  Map(0x1400, 0x205, 255, {0x60400010, 0x607A0020});
  std::vector<uint16_t> seen;
  od_.SetWriteHook(0x6040, 0, [&](const OdEntry&, std::span<const uint8_t> v) {
    seen.push_back(static_cast<uint16_t>(v[0] | (v[1] << 8)));
    return v[0] == 0xFF ? Result<void, SdoAbort>(Unexpected(SdoAbort::kDeviceState))
                        : Result<void, SdoAbort>{};
  });
  EXPECT_EQ(engine_.OnFrame(Frame("205#0F00E8030000"), At(0)), RpdoOutcome::kApplied);
  EXPECT_EQ(engine_.OnFrame(Frame("205#FF00D0070000"), At(1)), RpdoOutcome::kWriteRefused);
  EXPECT_EQ(seen, (std::vector<uint16_t>{0x000F, 0x00FF}));
  EXPECT_EQ(od_.Get<uint16_t>(0x6040, 0), 0x000F);  // refused: unchanged
  EXPECT_EQ(od_.Get<int32_t>(0x607A, 0), 2000);     // the other entry is still written
}

// Which entry was refused and why reaches the Node (EMCY 0x6320), for event-driven RPDOs at
// once and for synchronous ones at the SYNC that applies them; one report per RPDO unpacked.
TEST_F(PdoTest, RpdoWrites_ReportFirstRefusedEntryEventAndSync) {
  Map(0x1400, 0x205, 255, {0x60400010, 0x60600008});
  Map(0x1401, 0x305, 1, {0x607A0020, 0x60600008});
  od_.SetWriteHook(0x6060, 0, [](const OdEntry&, std::span<const uint8_t> v) {
    return v[0] == 2 ? Result<void, SdoAbort>(Unexpected(SdoAbort::kInvalidValue))
                     : Result<void, SdoAbort>{};
  });
  EXPECT_EQ(engine_.OnFrame(Frame("205#0F0001"), At(0)), RpdoOutcome::kApplied);
  EXPECT_THAT(engine_.rpdo_writes(), ElementsAre(RpdoWrite{0, std::nullopt}));
  engine_.ClearRpdoWrites();
  EXPECT_EQ(engine_.OnFrame(Frame("205#0F0002"), At(1)), RpdoOutcome::kWriteRefused);
  EXPECT_THAT(engine_.rpdo_writes(),
              ElementsAre(RpdoWrite{0, RefusedPdoEntry{0x6060, 0, SdoAbort::kInvalidValue}}));
  engine_.ClearRpdoWrites();
  EXPECT_EQ(engine_.OnFrame(Frame("305#E803000002"), At(2)), RpdoOutcome::kBuffered);
  EXPECT_THAT(engine_.rpdo_writes(), IsEmpty());  // nothing written yet
  engine_.OnSync(std::nullopt, At(3), out_);
  EXPECT_THAT(engine_.rpdo_writes(),
              ElementsAre(RpdoWrite{1, RefusedPdoEntry{0x6060, 0, SdoAbort::kInvalidValue}}));
  EXPECT_EQ(od_.Get<int32_t>(0x607A, 0), 1000);
}

TEST_F(PdoTest, EnterOperational_SendsEventDrivenOnce) {
  Map(0x1800, 0x185, 255, {0x60410010});
  engine_.OnEnterOperational(At(0));
  engine_.Tick(At(0), out_);
  engine_.Tick(At(1), out_);
  EXPECT_EQ(Join(out_), "185#0000");
}

}  // namespace
}  // namespace tvs::protocol::canopen
