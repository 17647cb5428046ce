#include "lm629/scripted_port.h"

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include "protocol/result_matchers.h"

namespace tvs::lm629 {
namespace {

using ::tvs::testing::IsError;
using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

TEST(ScriptedLm629Port, ExpectedSequence_RepliesAndPasses) {
  ScriptedLm629Port port({ReadStatusReturns(0x80),
                          ExpectCommand(Lm629Command::kReadSignals),
                          ReadDataReturns(0x01),
                          ExpectData(0x7E)});
  EXPECT_THAT(port.ReadStatus(), IsOkAndHolds(0x80));
  EXPECT_THAT(port.WriteCommand(0x0C), IsOk());
  EXPECT_THAT(port.ReadData(), IsOkAndHolds(0x01));
  EXPECT_THAT(port.WriteData(0x7E), IsOk());
  EXPECT_EQ(port.consumed(), 4u);
  port.Finalize();
}

TEST(ScriptedLm629Port, WrongByte_FailsWithBothTransactions) {
  ScriptedLm629Port port({ExpectCommand(Lm629Command::kLoadFilter)});
  EXPECT_NONFATAL_FAILURE(
      {
        const auto r = port.WriteCommand(0x1F);
        EXPECT_THAT(r, IsError(Lm629Error::kLinkError));
      },
      "got write command 1Fh (LTRJ), expected write command 1Eh (LFIL)");
  EXPECT_THAT(port.WriteCommand(0x1E), IsOk());
  port.Finalize();
}

TEST(ScriptedLm629Port, WrongKind_Fails) {
  ScriptedLm629Port port({ExpectData(0x00)});
  EXPECT_NONFATAL_FAILURE((void)port.ReadData(), "got read data, expected write data 00h");
  EXPECT_THAT(port.WriteData(0x00), IsOk());
  port.Finalize();
}

TEST(ScriptedLm629Port, ScriptExhausted_Fails) {
  ScriptedLm629Port port;
  EXPECT_NONFATAL_FAILURE((void)port.ReadStatus(), "read status (script exhausted)");
  port.Finalize();
}

TEST(ScriptedLm629Port, Finalize_LeftoverTransactions_Fails) {
  ScriptedLm629Port port({ReadStatusReturns(0x80), ExpectCommand(0x0E)});
  EXPECT_THAT(port.ReadStatus(), IsOkAndHolds(0x80));
  EXPECT_NONFATAL_FAILURE(port.Finalize(), "#1: write command 0Eh (undefined)");
}

TEST(ScriptedLm629Port, NoFinalize_FailsOnDestruction) {
  EXPECT_NONFATAL_FAILURE({ ScriptedLm629Port port; }, "destroyed without Finalize()");
}

TEST(ScriptedLm629Port, FailingTransaction_ReturnsItsError) {
  ScriptedLm629Port port({Failing(TransactionKind::kReadStatus, Lm629Error::kLinkError),
                          Failing(TransactionKind::kWriteData, Lm629Error::kLinkError, 0x12)});
  EXPECT_THAT(port.ReadStatus(), IsError(Lm629Error::kLinkError));
  EXPECT_THAT(port.WriteData(0x12), IsError(Lm629Error::kLinkError));
  port.Finalize();
}

}  // namespace
}  // namespace tvs::lm629
