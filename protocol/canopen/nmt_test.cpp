#include "protocol/canopen/nmt.h"

#include <gtest/gtest.h>

#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using ::tvs::testing::IsError;
using ::tvs::testing::IsOkAndHolds;

CanFrame Frame(const char* text) { return ParseCanFrame(text).value(); }

TEST(NmtCodec, EncodeCommand_StartNode5_MatchesCansend) {
  EXPECT_EQ(ToString(EncodeNmtCommand(NmtCommand::kStart, 5)), "000#0105");
  EXPECT_EQ(ToString(EncodeNmtCommand(NmtCommand::kResetNode, 0)), "000#8100");
  EXPECT_EQ(ToString(EncodeNmtCommand(NmtCommand::kResetCommunication, 127)), "000#827F");
}

TEST(NmtCodec, DecodeCommand_EveryCommand_ReturnsCommandAndNode) {
  EXPECT_THAT(DecodeNmtCommand(Frame("000#0105")), IsOkAndHolds(NmtRequest{NmtCommand::kStart, 5}));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#0200")), IsOkAndHolds(NmtRequest{NmtCommand::kStop, 0}));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#8005")),
              IsOkAndHolds(NmtRequest{NmtCommand::kEnterPreOperational, 5}));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#8105")),
              IsOkAndHolds(NmtRequest{NmtCommand::kResetNode, 5}));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#8205")),
              IsOkAndHolds(NmtRequest{NmtCommand::kResetCommunication, 5}));
}

TEST(NmtCodec, DecodeCommand_BadFrames_ReturnSpecificErrors) {
  EXPECT_THAT(DecodeNmtCommand(Frame("001#0105")), IsError(NmtDecodeError::kWrongCobId));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#01")), IsError(NmtDecodeError::kWrongLength));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#010500")), IsError(NmtDecodeError::kWrongLength));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#R2")), IsError(NmtDecodeError::kRemoteFrame));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#0305")), IsError(NmtDecodeError::kUnknownCommand));
  EXPECT_THAT(DecodeNmtCommand(Frame("000#0180")), IsError(NmtDecodeError::kBadNodeId));
}

TEST(NmtCodec, BootUpAndHeartbeat_Node5_MatchCandump) {
  EXPECT_EQ(ToString(EncodeBootUp(5)), "705#00");
  EXPECT_EQ(ToString(EncodeHeartbeat(5, NmtState::kOperational)), "705#05");
  EXPECT_EQ(ToString(EncodeHeartbeat(5, NmtState::kPreOperational)), "705#7F");
  EXPECT_EQ(ToString(EncodeHeartbeat(5, NmtState::kStopped)), "705#04");
}

TEST(NmtCodec, DecodeErrorControl_HeartbeatAndBootUp_ReturnsNodeAndState) {
  EXPECT_THAT(DecodeErrorControl(Frame("701#05")),
              IsOkAndHolds(ErrorControlMessage{1, NmtState::kOperational}));
  EXPECT_THAT(DecodeErrorControl(Frame("77F#00")),
              IsOkAndHolds(ErrorControlMessage{127, NmtState::kInitialising}));
  // Node-guarding toggle bit 7 is ignored.
  EXPECT_THAT(DecodeErrorControl(Frame("702#FF")),
              IsOkAndHolds(ErrorControlMessage{2, NmtState::kPreOperational}));
}

TEST(NmtCodec, DecodeErrorControl_BadFrames_ReturnSpecificErrors) {
  EXPECT_THAT(DecodeErrorControl(Frame("700#05")), IsError(NmtDecodeError::kWrongCobId));
  EXPECT_THAT(DecodeErrorControl(Frame("780#05")), IsError(NmtDecodeError::kWrongCobId));
  EXPECT_THAT(DecodeErrorControl(Frame("701#R1")), IsError(NmtDecodeError::kRemoteFrame));
  EXPECT_THAT(DecodeErrorControl(Frame("701#0500")), IsError(NmtDecodeError::kWrongLength));
  EXPECT_THAT(DecodeErrorControl(Frame("701#06")), IsError(NmtDecodeError::kUnknownState));
}

TEST(NmtServices, EachState_AllowsTheServicesOfCiA301Table) {
  EXPECT_TRUE(IsServiceAllowed(NmtState::kOperational, NmtService::kPdo));
  EXPECT_TRUE(IsServiceAllowed(NmtState::kOperational, NmtService::kSdo));
  EXPECT_FALSE(IsServiceAllowed(NmtState::kPreOperational, NmtService::kPdo));
  EXPECT_TRUE(IsServiceAllowed(NmtState::kPreOperational, NmtService::kSdo));
  EXPECT_TRUE(IsServiceAllowed(NmtState::kPreOperational, NmtService::kEmcy));
  EXPECT_TRUE(IsServiceAllowed(NmtState::kPreOperational, NmtService::kSync));
  EXPECT_FALSE(IsServiceAllowed(NmtState::kStopped, NmtService::kSdo));
  EXPECT_FALSE(IsServiceAllowed(NmtState::kStopped, NmtService::kPdo));
  EXPECT_FALSE(IsServiceAllowed(NmtState::kStopped, NmtService::kEmcy));
  EXPECT_FALSE(IsServiceAllowed(NmtState::kStopped, NmtService::kSync));
  EXPECT_TRUE(IsServiceAllowed(NmtState::kStopped, NmtService::kHeartbeat));
  EXPECT_FALSE(IsServiceAllowed(NmtState::kInitialising, NmtService::kHeartbeat));
}

TEST(NmtSlave, Boot_GoesToPreOperationalWithBootUpAndApplicationReset) {
  NmtSlave nmt(5);
  EXPECT_EQ(nmt.state(), NmtState::kInitialising);
  EXPECT_EQ(nmt.Boot(),
            (NmtTransition{
                NmtState::kInitialising, NmtState::kPreOperational, NmtReset::kApplication, true}));
  EXPECT_EQ(nmt.state(), NmtState::kPreOperational);
}

TEST(NmtSlave, Commands_FollowTheStateDiagram) {
  NmtSlave nmt(5);
  (void)nmt.Boot();
  EXPECT_EQ(
      nmt.OnCommand({NmtCommand::kStart, 5}),
      (NmtTransition{NmtState::kPreOperational, NmtState::kOperational, NmtReset::kNone, false}));
  EXPECT_EQ(nmt.OnCommand({NmtCommand::kStop, 0}),
            (NmtTransition{NmtState::kOperational, NmtState::kStopped, NmtReset::kNone, false}));
  EXPECT_EQ(nmt.OnCommand({NmtCommand::kEnterPreOperational, 5}),
            (NmtTransition{NmtState::kStopped, NmtState::kPreOperational, NmtReset::kNone, false}));
  EXPECT_EQ(
      nmt.OnCommand({NmtCommand::kResetCommunication, 5}),
      (NmtTransition{
          NmtState::kPreOperational, NmtState::kPreOperational, NmtReset::kCommunication, true}));
  (void)nmt.OnCommand({NmtCommand::kStop, 5});
  EXPECT_EQ(
      nmt.OnCommand({NmtCommand::kResetNode, 0}),
      (NmtTransition{NmtState::kStopped, NmtState::kPreOperational, NmtReset::kApplication, true}));
}

TEST(NmtSlave, CommandForOtherNode_IsIgnored) {
  NmtSlave nmt(5);
  (void)nmt.Boot();
  EXPECT_EQ(nmt.OnCommand({NmtCommand::kStart, 6}), std::nullopt);
  EXPECT_EQ(nmt.state(), NmtState::kPreOperational);
}

}  // namespace
}  // namespace tvs::protocol::canopen
