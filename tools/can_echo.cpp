// can-echo: the smallest possible SDO responder on a raw CAN socket, as the physical limit
// for the SDO round-trip benchmark: it answers every 0x600+id frame with a fixed expedited
// upload response on 0x580+id, and nothing else. No CANopen logic, no event loop beyond one
// blocking read. Usage: can-echo IFACE NODE_ID
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: can-echo IFACE NODE_ID\n");
    return 2;
  }
  const unsigned node = static_cast<unsigned>(std::atoi(argv[2]));
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) {
    std::perror("socket");
    return 1;
  }
  can_filter f{0x600 + node, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG};
  ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, &f, sizeof f);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(if_nametoindex(argv[1]));
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
    std::perror("bind");
    return 1;
  }
  can_frame rx{}, tx{};
  tx.can_id = 0x580 + node;
  tx.len = 8;
  const unsigned char answer[8] = {0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00};
  std::memcpy(tx.data, answer, 8);
  while (::read(fd, &rx, sizeof rx) == static_cast<ssize_t>(sizeof rx)) {
    if (::write(fd, &tx, sizeof tx) != static_cast<ssize_t>(sizeof tx))
      return 1;
  }
  return 0;
}
