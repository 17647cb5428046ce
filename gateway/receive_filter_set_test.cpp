// ReceiveFilterSet (gateway/socketcan_bus.h): the daemon's kernel filters are re-applied only
// when the set of COB-IDs really changed. A fake `apply` stands in for SocketCanBus::SetFilters.
#include <gtest/gtest.h>

#include <cerrno>
#include <functional>
#include <vector>

#include "gateway/socketcan_bus.h"

namespace tvs::gateway {
namespace {

struct FakeBus {
  int calls = 0;
  bool fail = false;
  std::vector<uint32_t> last;  // the ids of the last filter list applied
  Result<void, SysError> operator()(std::span<const CanFilter> filters) {
    ++calls;
    if (fail)
      return Unexpected(SysError{ENETDOWN, "CAN_RAW_FILTER"});
    last.clear();
    for (const CanFilter& f : filters) {
      EXPECT_EQ(f.mask, 0x7FFu);
      EXPECT_FALSE(f.extended);
      last.push_back(f.id);
    }
    return {};
  }
};

TEST(ReceiveFilterSet, AppliesTheFirstSet_ThenOnlyChanges) {
  ReceiveFilterSet set;
  FakeBus bus;
  const uint32_t boot[] = {0x000, 0x080, 0x607};
  auto r = set.Update(boot, std::ref(bus));
  ASSERT_TRUE(r.has_value());
  EXPECT_TRUE(r.value());
  EXPECT_EQ(bus.calls, 1);
  EXPECT_EQ(bus.last, (std::vector<uint32_t>{0x000, 0x080, 0x607}));
  // The same set after every receive batch: no setsockopt.
  for (int i = 0; i < 100; ++i) {
    r = set.Update(boot, std::ref(bus));
    ASSERT_TRUE(r.has_value());
    EXPECT_FALSE(r.value());
  }
  EXPECT_EQ(bus.calls, 1);
  // An RPDO became valid: applied once.
  const uint32_t rpdo[] = {0x000, 0x080, 0x207, 0x607};
  EXPECT_TRUE(set.Update(rpdo, std::ref(bus)).value());
  EXPECT_TRUE(set.Update(boot, std::ref(bus)).value());  // and back
  EXPECT_FALSE(set.Update(boot, std::ref(bus)).value());
  EXPECT_EQ(bus.calls, 3);
  // A shorter set that is a prefix of the one in force is a change too.
  const uint32_t fewer[] = {0x000, 0x080};
  EXPECT_TRUE(set.Update(fewer, std::ref(bus)).value());
  EXPECT_EQ(bus.last, (std::vector<uint32_t>{0x000, 0x080}));
  EXPECT_EQ(bus.calls, 4);
}

TEST(ReceiveFilterSet, FailedApply_KeepsTheOldSet_AndRetriesNextTime) {
  ReceiveFilterSet set;
  FakeBus bus;
  const uint32_t a[] = {0x000, 0x607};
  const uint32_t b[] = {0x000, 0x207, 0x607};
  ASSERT_TRUE(set.Update(a, std::ref(bus)).value());
  bus.fail = true;
  auto r = set.Update(b, std::ref(bus));
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, ENETDOWN);
  EXPECT_EQ(std::vector<uint32_t>(set.ids().begin(), set.ids().end()),
            (std::vector<uint32_t>{0x000, 0x607}));
  bus.fail = false;
  EXPECT_TRUE(set.Update(b, std::ref(bus)).value());
  EXPECT_EQ(bus.calls, 3);
}

TEST(ReceiveFilterSet, Forget_NewSocketGetsTheSetAgain) {
  ReceiveFilterSet set;
  FakeBus bus;
  const uint32_t a[] = {0x000, 0x607};
  ASSERT_TRUE(set.Update(a, std::ref(bus)).value());
  set.Forget();  // the interface came back: a fresh socket receives everything
  EXPECT_TRUE(set.Update(a, std::ref(bus)).value());
  EXPECT_EQ(bus.calls, 2);
}

TEST(ReceiveFilterSet, EmptySet_IsAppliedOnce) {
  ReceiveFilterSet set;
  FakeBus bus;
  EXPECT_TRUE(set.Update({}, std::ref(bus)).value());
  EXPECT_FALSE(set.Update({}, std::ref(bus)).value());
  EXPECT_EQ(bus.calls, 1);
}

}  // namespace
}  // namespace tvs::gateway
