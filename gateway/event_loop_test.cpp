#include "gateway/event_loop.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/epoll.h>
#include <unistd.h>

#include "protocol/result_matchers.h"

namespace tvs::gateway {
namespace {

using ::tvs::testing::IsOk;

std::unique_ptr<EventLoop> MakeLoop() {
  auto loop = EventLoop::Create();
  EXPECT_THAT(loop, IsOk());
  return loop ? std::move(loop).value() : nullptr;
}

TEST(EventLoop, ReadableFd_RunsItsHandler) {
  auto loop = MakeLoop();
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  int calls = 0;
  ASSERT_THAT(loop->Add(p[0],
                        EPOLLIN,
                        [&](uint32_t ev) {
                          EXPECT_TRUE(ev & EPOLLIN);
                          char c;
                          ASSERT_EQ(::read(p[0], &c, 1), 1);
                          ++calls;
                        }),
              IsOk());
  ASSERT_EQ(::write(p[1], "x", 1), 1);
  ASSERT_THAT(loop->RunOnce(std::chrono::seconds(5)), IsOk());
  EXPECT_EQ(calls, 1);
  loop->Remove(p[0]);
  ::close(p[0]);
  ::close(p[1]);
}

TEST(EventLoop, PastDeadline_FiresOnce) {
  auto loop = MakeLoop();
  int fired = 0;
  loop->OnDeadline([&] { ++fired; });
  loop->SetDeadline(std::chrono::steady_clock::now() - std::chrono::seconds(1));
  ASSERT_THAT(loop->RunOnce(std::chrono::seconds(5)), IsOk());
  EXPECT_EQ(fired, 1);
  // One-shot: nothing more without re-arming.
  ASSERT_THAT(loop->RunOnce(std::chrono::milliseconds(0)), IsOk());
  EXPECT_EQ(fired, 1);
}

TEST(EventLoop, SameDeadlineAgainAfterItFired_FiresAgain) {
  auto loop = MakeLoop();
  int fired = 0;
  loop->OnDeadline([&] { ++fired; });
  const auto past = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  loop->SetDeadline(past);
  ASSERT_THAT(loop->RunOnce(std::chrono::seconds(5)), IsOk());
  loop->SetDeadline(past);  // not skipped: the timer is no longer armed
  ASSERT_THAT(loop->RunOnce(std::chrono::seconds(5)), IsOk());
  EXPECT_EQ(fired, 2);
}

TEST(EventLoop, DisarmedDeadline_NeverFires) {
  auto loop = MakeLoop();
  int fired = 0;
  loop->OnDeadline([&] { ++fired; });
  loop->SetDeadline(std::chrono::steady_clock::now() - std::chrono::seconds(1));
  loop->SetDeadline(std::nullopt);
  ASSERT_THAT(loop->RunOnce(std::chrono::milliseconds(0)), IsOk());
  EXPECT_EQ(fired, 0);
}

TEST(EventLoop, Signal_IsDeliveredThroughTheLoop) {
  auto loop = MakeLoop();
  int got = 0;
  ASSERT_THAT(loop->HandleSignals({SIGUSR1},
                                  [&](int s) {
                                    got = s;
                                    loop->Stop();
                                  }),
              IsOk());
  ASSERT_EQ(::raise(SIGUSR1), 0);  // blocked, so it waits on the signalfd
  ASSERT_THAT(loop->Run(), IsOk());
  EXPECT_EQ(got, SIGUSR1);
}

TEST(EventLoop, HandlerRemovingItself_IsSafe) {
  auto loop = MakeLoop();
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  ASSERT_EQ(::write(p[1], "x", 1), 1);
  ASSERT_THAT(loop->Add(p[0], EPOLLIN, [&](uint32_t) { loop->Remove(p[0]); }), IsOk());
  ASSERT_THAT(loop->RunOnce(std::chrono::seconds(5)), IsOk());
  ASSERT_THAT(loop->RunOnce(std::chrono::milliseconds(0)), IsOk());
  ::close(p[0]);
  ::close(p[1]);
}

}  // namespace
}  // namespace tvs::gateway
