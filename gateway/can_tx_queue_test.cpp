#include "gateway/can_tx_queue.h"

#include <gtest/gtest.h>

#include <vector>

namespace tvs::gateway {
namespace {

using protocol::CanFrame;
using Outcome = CanTxQueue::WriteOutcome;

CanFrame Frame(uint32_t id) {
  CanFrame f;
  f.id = id;
  f.len = 1;
  f.data[0] = static_cast<uint8_t>(id);
  return f;
}

// A writer that answers from a script and records what it wrote.
struct ScriptedWriter {
  std::vector<Outcome> script;
  std::vector<uint32_t> written;
  Outcome operator()(const CanFrame& f) {
    const Outcome o = script.empty() ? Outcome::kWritten : script.front();
    if (!script.empty())
      script.erase(script.begin());
    if (o == Outcome::kWritten)
      written.push_back(f.id);
    return o;
  }
};

TEST(CanTxQueue, WritableSocket_SendsImmediately) {
  CanTxQueue q(4);
  ScriptedWriter w;
  auto writer = [&](const CanFrame& f) { return w(f); };
  EXPECT_EQ(q.Send(Frame(1), writer), CanTxQueue::SendOutcome::kSent);
  EXPECT_TRUE(q.empty());
  EXPECT_EQ(w.written, (std::vector<uint32_t>{1}));
}

TEST(CanTxQueue, Enobufs_QueuesAndFlushesInOrder) {
  CanTxQueue q(4);
  ScriptedWriter w{{Outcome::kRetryLater}, {}};
  auto writer = [&](const CanFrame& f) { return w(f); };
  EXPECT_EQ(q.Send(Frame(1), writer), CanTxQueue::SendOutcome::kQueued);
  // Frame 2 must not overtake frame 1, even though the socket would take it now.
  EXPECT_EQ(q.Send(Frame(2), writer), CanTxQueue::SendOutcome::kQueued);
  EXPECT_TRUE(w.written.empty());
  EXPECT_EQ(q.size(), 2u);
  EXPECT_TRUE(q.FlushPending(writer));
  EXPECT_TRUE(q.empty());
  EXPECT_EQ(w.written, (std::vector<uint32_t>{1, 2}));
  EXPECT_EQ(q.deferred(), 2u);
}

TEST(CanTxQueue, FlushStopsAtRetryLater_KeepsRest) {
  CanTxQueue q(4);
  ScriptedWriter w{{Outcome::kRetryLater, Outcome::kWritten, Outcome::kRetryLater}, {}};
  auto writer = [&](const CanFrame& f) { return w(f); };
  q.Send(Frame(1), writer);
  q.Send(Frame(2), writer);
  EXPECT_TRUE(q.FlushPending(writer));
  EXPECT_EQ(w.written, (std::vector<uint32_t>{1}));
  EXPECT_EQ(q.size(), 1u);
}

TEST(CanTxQueue, FullQueue_RefusesAndCounts) {
  CanTxQueue q(2);
  ScriptedWriter w{{Outcome::kRetryLater}, {}};
  auto writer = [&](const CanFrame& f) { return w(f); };
  EXPECT_EQ(q.Send(Frame(1), writer), CanTxQueue::SendOutcome::kQueued);
  EXPECT_EQ(q.Send(Frame(2), writer), CanTxQueue::SendOutcome::kQueued);
  EXPECT_EQ(q.Send(Frame(3), writer), CanTxQueue::SendOutcome::kQueueFull);
  EXPECT_EQ(q.refused(), 1u);
  EXPECT_EQ(q.size(), 2u);
}

TEST(CanTxQueue, HardFailure_ReportedNotQueued) {
  CanTxQueue q(2);
  ScriptedWriter w{{Outcome::kFailed}, {}};
  auto writer = [&](const CanFrame& f) { return w(f); };
  EXPECT_EQ(q.Send(Frame(1), writer), CanTxQueue::SendOutcome::kFailed);
  EXPECT_TRUE(q.empty());
  EXPECT_EQ(q.failed(), 1u);
}

TEST(CanTxQueue, HardFailureDuringFlush_DropsThatFrameOnlyAndSaysSo) {
  CanTxQueue q(4);
  ScriptedWriter w{{Outcome::kRetryLater, Outcome::kFailed}, {}};
  auto writer = [&](const CanFrame& f) { return w(f); };
  q.Send(Frame(1), writer);
  q.Send(Frame(2), writer);
  EXPECT_FALSE(q.FlushPending(writer));
  EXPECT_EQ(q.failed(), 1u);
  EXPECT_EQ(q.size(), 1u);
  EXPECT_TRUE(q.FlushPending(writer));
  EXPECT_EQ(w.written, (std::vector<uint32_t>{2}));
}

}  // namespace
}  // namespace tvs::gateway
