#include "firmware/core/lm629_bus.h"

#include <gtest/gtest.h>

#include "firmware/core/fake_hal.h"

namespace tvs::firmware {

void PrintTo(BusStatus s, std::ostream* os) {
  *os << (s == BusStatus::kOk ? "kOk" : "kBusyTimeout");
}

namespace {

using testing::FakeHal;

class Lm629BusTest : public ::testing::Test {
 protected:
  void SetUp() override { bus_.Init(); }
  FakeHal hal_;
  PinLm629Bus<FakeHal> bus_{hal_};
};

TEST_F(Lm629BusTest, Init_LeavesBusIdleWithoutTransfers) {
  EXPECT_EQ(hal_.Trace(), "");
  EXPECT_TRUE(hal_.violations().empty());
}

TEST_F(Lm629BusTest, WriteCommand_PollsStatusThenWritesCommandPort) {
  EXPECT_EQ(bus_.WriteCommand(0, 0x1F), BusStatus::kOk);
  EXPECT_EQ(hal_.Trace(), "0:S 80 0:C 1F");
  EXPECT_TRUE(hal_.violations().empty()) << hal_.violations().front();
}

TEST_F(Lm629BusTest, CommandThenWord_PollsBeforeWordButNotBetweenItsBytes) {
  ASSERT_EQ(bus_.WriteCommand(0, 0x1F), BusStatus::kOk);
  ASSERT_EQ(bus_.WriteWord(0, 0x002A), BusStatus::kOk);
  // The busy poll after the command sees 81 (busy) then 80; both bytes then go back to back.
  EXPECT_EQ(hal_.Trace(), "0:S 80 0:C 1F 0:S 81 0:S 80 0:W 00 0:W 2A");
  EXPECT_TRUE(hal_.violations().empty()) << hal_.violations().front();
}

TEST_F(Lm629BusTest, ReadLong_IsTwoWordsHighFirstEachAfterABusyPoll) {
  hal_.chip[1].read_bytes = {0x00, 0x01, 0xE2, 0x40};
  ASSERT_EQ(bus_.WriteCommand(1, 0x0A), BusStatus::kOk);  // RDRP
  uint32_t value = 0;
  ASSERT_EQ(bus_.ReadLong(1, &value), BusStatus::kOk);
  EXPECT_EQ(value, 123456u);
  EXPECT_EQ(hal_.Trace(), "1:S 80 1:C 0A 1:S 81 1:S 80 1:R 00 1:R 01 1:S 81 1:S 80 1:R E2 1:R 40");
  EXPECT_TRUE(hal_.violations().empty()) << hal_.violations().front();
}

TEST_F(Lm629BusTest, LongBusy_IsWaitedOut) {
  hal_.chip[0].busy_polls = 25;  // ~25 µs, the datasheet's typical busy time
  ASSERT_EQ(bus_.WriteCommand(0, 0x01), BusStatus::kOk);
  EXPECT_EQ(bus_.WriteCommand(0, 0x04), BusStatus::kOk);
  EXPECT_EQ(hal_.Trace(false), "0:C 01 0:C 04");
  EXPECT_EQ(hal_.events().size(), 1u + 1u + 25u + 1u + 1u);
  EXPECT_TRUE(hal_.violations().empty()) << hal_.violations().front();
}

TEST_F(Lm629BusTest, StuckBusy_TimesOutAfter200usWithoutWriting) {
  hal_.chip[0].stuck_busy = true;
  hal_.now_us = 1000;
  EXPECT_EQ(bus_.WriteCommand(0, 0x01), BusStatus::kBusyTimeout);
  EXPECT_EQ(hal_.Trace(false), "");
  // One fake microsecond per status read: it gives up on the first read past 200 µs.
  EXPECT_EQ(hal_.now_us, 1000u + kBusyTimeoutUs + 1u);
  EXPECT_TRUE(hal_.violations().empty()) << hal_.violations().front();
}

TEST_F(Lm629BusTest, StuckBusy_WordReadAlsoTimesOut) {
  hal_.chip[0].stuck_busy = true;
  uint16_t word = 0x5555;
  EXPECT_EQ(bus_.ReadWord(0, &word), BusStatus::kBusyTimeout);
  EXPECT_EQ(word, 0x5555);
}

TEST_F(Lm629BusTest, ReadStatus_IsOneRawReadEvenWhenBusy) {
  hal_.chip[0].stuck_busy = true;
  EXPECT_EQ(bus_.ReadStatus(0), 0x81);
  EXPECT_EQ(hal_.Trace(), "0:S 81");
}

TEST_F(Lm629BusTest, PulseReset_HoldsRstLow10usThenStatusIsZero) {
  hal_.chip[0].status = 0x84;
  bus_.PulseReset(0);
  EXPECT_EQ(bus_.ReadStatus(0), 0x00);
  EXPECT_EQ(hal_.Trace(), "0:RST 10us 0:S 00");
  EXPECT_TRUE(hal_.violations().empty()) << hal_.violations().front();
}

// The fake must catch drivers that break the busy protocol, or the tests above prove nothing.
TEST(FakeHal, CommandWithoutBusyPoll_IsAViolation) {
  FakeHal hal;
  hal.SetPsPin(false);
  hal.WriteDataBus(0x01);
  hal.SetDataBusOutput(true);
  hal.SetCsPin(0, false);
  hal.SetWrPin(false);
  hal.StrobeDelay();
  hal.SetWrPin(true);
  hal.SetCsPin(0, true);
  ASSERT_EQ(hal.violations().size(), 1u);
  EXPECT_EQ(hal.violations()[0], "command written without a not-busy status read first");
}

TEST(FakeHal, StatusPollBetweenWordBytes_AndMissingStrobeDelay_AreViolations) {
  FakeHal hal;
  hal.chip[0].read_bytes = {0x12, 0x34};
  PinLm629Bus<FakeHal> bus(hal);
  bus.Init();
  uint8_t status = 0;
  ASSERT_EQ(bus.WaitNotBusy(0, &status), BusStatus::kOk);
  // First byte of a data word by hand, without StrobeDelay().
  hal.SetPsPin(true);
  hal.SetCsPin(0, false);
  hal.SetRdPin(false);
  hal.ReadDataBus();
  hal.SetRdPin(true);
  hal.SetCsPin(0, true);
  bus.ReadStatus(0);  // forbidden here
  ASSERT_EQ(hal.violations().size(), 2u);
  EXPECT_EQ(hal.violations()[0], "D0-D7 sampled before StrobeDelay() (T10 read access 180 ns)");
  EXPECT_EQ(hal.violations()[1], "status polled between the two bytes of a word");
}

TEST(FakeHal, BothChipsSelected_IsAViolation) {
  FakeHal hal;
  hal.SetCsPin(0, false);
  hal.SetCsPin(1, false);
  hal.SetPsPin(false);
  hal.SetRdPin(false);
  hal.SetRdPin(true);
  ASSERT_EQ(hal.violations().size(), 1u);
  EXPECT_EQ(hal.violations()[0], "/RD strobe without exactly one /CS low");
}

}  // namespace
}  // namespace tvs::firmware
