#include "gateway/socketcan_bus.h"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <vector>

namespace tvs::gateway {
namespace {

can_frame ToKernel(const protocol::CanFrame& f) {
  can_frame k{};
  k.can_id = f.extended ? ((f.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (f.id & CAN_SFF_MASK);
  if (f.rtr)
    k.can_id |= CAN_RTR_FLAG;
  k.len = f.len;
  if (!f.rtr)
    std::memcpy(k.data, f.data.data(), f.len);
  return k;
}

protocol::CanFrame FromKernel(const can_frame& k) {
  protocol::CanFrame f;
  f.extended = (k.can_id & CAN_EFF_FLAG) != 0;
  f.id = f.extended ? (k.can_id & CAN_EFF_MASK) : (k.can_id & CAN_SFF_MASK);
  f.rtr = (k.can_id & CAN_RTR_FLAG) != 0;
  f.len = k.len > CAN_MAX_DLEN ? CAN_MAX_DLEN : k.len;
  if (!f.rtr)
    std::memcpy(f.data.data(), k.data, f.len);
  return f;
}

}  // namespace

bool CanErrorReport::bus_off() const { return (error_class & CAN_ERR_BUSOFF) != 0; }
bool CanErrorReport::restarted() const { return (error_class & CAN_ERR_RESTARTED) != 0; }

std::string CanErrorReport::Describe() const {
  struct Name {
    uint32_t bit;
    const char* text;
  };
  static constexpr Name kNames[] = {
      {CAN_ERR_TX_TIMEOUT, "tx timeout"},
      {CAN_ERR_LOSTARB, "lost arbitration"},
      {CAN_ERR_CRTL, "controller problem"},
      {CAN_ERR_PROT, "protocol violation"},
      {CAN_ERR_TRX, "transceiver status"},
      {CAN_ERR_ACK, "no ack"},
      {CAN_ERR_BUSOFF, "bus-off"},
      {CAN_ERR_BUSERROR, "bus error"},
      {CAN_ERR_RESTARTED, "restarted"},
  };
  std::string out;
  for (const Name& n : kNames) {
    if ((error_class & n.bit) == 0)
      continue;
    if (!out.empty())
      out += ", ";
    out += n.text;
  }
  if ((error_class & CAN_ERR_CRTL) != 0) {
    const uint8_t c = data[1];
    if (c & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW))
      out += " (buffer overflow)";
    if (c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE))
      out += " (error passive)";
    if (c & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING))
      out += " (error warning)";
  }
  return out.empty() ? "unspecified error" : out;
}

SocketCanBus::SocketCanBus(int fd, std::string ifname, size_t tx_queue_frames)
    : fd_(fd), ifname_(std::move(ifname)), tx_queue_(tx_queue_frames) {}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0)
    ::close(fd_);
}

Result<std::unique_ptr<SocketCanBus>, SysError> SocketCanBus::Open(const std::string& ifname,
                                                                   const Options& options) {
  if (ifname.empty() || ifname.size() >= IFNAMSIZ) {
    return Unexpected(SysError{ENODEV, "interface name '" + ifname + "'"});
  }
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0)
    return Unexpected(LastSysError("socket(PF_CAN)"));
  std::unique_ptr<SocketCanBus> bus(new SocketCanBus(fd, ifname, options.tx_queue_frames));

  ifreq ifr{};
  std::strncpy(ifr.ifr_name, ifname.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0)
    return Unexpected(LastSysError("find " + ifname));
  const int ifindex = ifr.ifr_ifindex;
  if (::ioctl(fd, SIOCGIFFLAGS, &ifr) < 0)
    return Unexpected(LastSysError("flags of " + ifname));
  if ((ifr.ifr_flags & IFF_UP) == 0) {
    return Unexpected(SysError{ENETDOWN, "interface " + ifname + " is down"});
  }

  const int on = 1;
  if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0) {
    return Unexpected(LastSysError("SO_TIMESTAMPNS"));
  }
  if (::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) < 0) {
    return Unexpected(LastSysError("SO_RXQ_OVFL"));
  }
  // SO_RCVBUFFORCE goes past net.core.rmem_max but needs CAP_NET_ADMIN; without it,
  // SO_RCVBUF gives what rmem_max allows (the kernel caps it silently).
  if (options.rcvbuf_bytes > 0 &&
      ::setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &options.rcvbuf_bytes, sizeof(int)) < 0 &&
      ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &options.rcvbuf_bytes, sizeof(int)) < 0) {
    return Unexpected(LastSysError("SO_RCVBUF"));
  }
  if (options.receive_errors) {
    const can_err_mask_t mask = CAN_ERR_MASK;
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) < 0) {
      return Unexpected(LastSysError("CAN_RAW_ERR_FILTER"));
    }
  }

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifindex;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
    return Unexpected(LastSysError("bind " + ifname));
  }
  return bus;
}

Result<void, SysError> SocketCanBus::SetFilters(std::span<const CanFilter> filters) {
  std::vector<can_filter> k;
  k.reserve(filters.size());
  for (const CanFilter& f : filters) {
    can_filter cf{};
    if (f.extended) {
      cf.can_id = (f.id & CAN_EFF_MASK) | CAN_EFF_FLAG;
      cf.can_mask = (f.mask & CAN_EFF_MASK) | CAN_EFF_FLAG;
    } else {
      cf.can_id = f.id & CAN_SFF_MASK;
      cf.can_mask = (f.mask & CAN_SFF_MASK) | CAN_EFF_FLAG;
    }
    k.push_back(cf);
  }
  // An empty filter list (optlen 0) makes the kernel deliver no data frames at all.
  if (::setsockopt(fd_,
                   SOL_CAN_RAW,
                   CAN_RAW_FILTER,
                   k.empty() ? nullptr : k.data(),
                   static_cast<socklen_t>(k.size() * sizeof(can_filter))) < 0) {
    return Unexpected(LastSysError("CAN_RAW_FILTER on " + ifname_));
  }
  return {};
}

Result<void, SysError> SocketCanBus::AcceptAll() {
  const can_filter all{0, 0};
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, &all, sizeof all) < 0) {
    return Unexpected(LastSysError("CAN_RAW_FILTER on " + ifname_));
  }
  return {};
}

CanTxQueue::WriteOutcome SocketCanBus::WriteOne(const protocol::CanFrame& frame) {
  const can_frame k = ToKernel(frame);
  for (;;) {
    const ssize_t n = ::write(fd_, &k, sizeof k);
    if (n == static_cast<ssize_t>(sizeof k))
      return CanTxQueue::WriteOutcome::kWritten;
    if (n < 0 && errno == EINTR)
      continue;
    if (n < 0 && (errno == ENOBUFS || errno == EAGAIN)) {
      return CanTxQueue::WriteOutcome::kRetryLater;
    }
    last_tx_error_ =
        n < 0 ? LastSysError("write " + ifname_) : SysError{EIO, "short write on " + ifname_};
    return CanTxQueue::WriteOutcome::kFailed;
  }
}

CanTxQueue::SendOutcome SocketCanBus::Send(const protocol::CanFrame& frame) {
  return tx_queue_.Send(frame, [this](const protocol::CanFrame& f) { return WriteOne(f); });
}

bool SocketCanBus::FlushTx() {
  return tx_queue_.FlushPending([this](const protocol::CanFrame& f) { return WriteOne(f); });
}

Result<std::optional<ReceivedFrame>, SysError> SocketCanBus::ReceiveFrameUntil(
    std::chrono::steady_clock::time_point deadline) {
  for (;;) {
    GW_TRY_ASSIGN(std::optional<CanRxEvent> ev, Receive());
    if (ev) {
      if (auto* f = std::get_if<ReceivedFrame>(&*ev))
        return std::optional<ReceivedFrame>(*f);
      continue;
    }
    const auto left =
        std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0)
      return std::optional<ReceivedFrame>();
    pollfd p{fd_, POLLIN, 0};
    ::poll(&p, 1, static_cast<int>(left.count()));
  }
}

namespace {

// The kernel's control messages for one received frame: timestamp and drop counter.
constexpr size_t kControlBytes = CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(uint32_t));

// An event from a received kernel frame and its control messages; SO_RXQ_OVFL updates
// `dropped`.
CanRxEvent DecodeReceived(const can_frame& k, msghdr& msg, uint32_t& dropped) {
  std::chrono::nanoseconds ts{0};
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET)
      continue;
    if (c->cmsg_type == SO_TIMESTAMPNS) {
      timespec t;
      std::memcpy(&t, CMSG_DATA(c), sizeof t);
      ts = std::chrono::seconds(t.tv_sec) + std::chrono::nanoseconds(t.tv_nsec);
    } else if (c->cmsg_type == SO_RXQ_OVFL) {
      std::memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
    }
  }
  if ((k.can_id & CAN_ERR_FLAG) != 0) {
    CanErrorReport e;
    e.error_class = k.can_id & CAN_ERR_MASK;
    std::memcpy(e.data.data(), k.data, 8);
    e.timestamp = ts;
    return e;
  }
  return ReceivedFrame{FromKernel(k), ts};
}

}  // namespace

Result<std::optional<CanRxEvent>, SysError> SocketCanBus::Receive() {
  can_frame k{};
  iovec iov{&k, sizeof k};
  alignas(cmsghdr) char control[kControlBytes];
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;

  ssize_t n;
  do {
    n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
  } while (n < 0 && errno == EINTR);
  if (n < 0) {
    if (errno == EAGAIN)
      return std::optional<CanRxEvent>{};
    return Unexpected(LastSysError("read " + ifname_));
  }
  if (static_cast<size_t>(n) < sizeof k) {
    return Unexpected(SysError{EBADMSG, "short CAN frame on " + ifname_});
  }
  return std::optional<CanRxEvent>(DecodeReceived(k, msg, kernel_dropped_));
}

Result<size_t, SysError> SocketCanBus::ReceiveBatch(std::span<CanRxEvent> out) {
  const size_t want = std::min(out.size(), kMaxBatch);
  if (want == 0)
    return size_t{0};
  std::array<can_frame, kMaxBatch> frames;
  std::array<iovec, kMaxBatch> iov;
  alignas(cmsghdr) std::array<std::array<char, kControlBytes>, kMaxBatch> control;
  std::array<mmsghdr, kMaxBatch> msgs;
  for (size_t i = 0; i < want; ++i) {
    iov[i] = iovec{&frames[i], sizeof(can_frame)};
    msgs[i] = mmsghdr{};
    msgs[i].msg_hdr.msg_iov = &iov[i];
    msgs[i].msg_hdr.msg_iovlen = 1;
    msgs[i].msg_hdr.msg_control = control[i].data();
    msgs[i].msg_hdr.msg_controllen = kControlBytes;
  }
  int n;
  do {
    n = ::recvmmsg(fd_, msgs.data(), static_cast<unsigned>(want), MSG_DONTWAIT, nullptr);
  } while (n < 0 && errno == EINTR);
  if (n < 0) {
    if (errno == EAGAIN)
      return size_t{0};
    return Unexpected(LastSysError("read " + ifname_));
  }
  for (int i = 0; i < n; ++i) {
    if (msgs[i].msg_len < sizeof(can_frame))
      return Unexpected(SysError{EBADMSG, "short CAN frame on " + ifname_});
    out[i] = DecodeReceived(frames[i], msgs[i].msg_hdr, kernel_dropped_);
  }
  return static_cast<size_t>(n);
}

}  // namespace tvs::gateway
