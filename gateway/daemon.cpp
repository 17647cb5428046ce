#include "gateway/daemon.h"

#include <signal.h>
#include <sys/epoll.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <algorithm>

#include "gateway/atomic_file.h"
#include "gateway/log.h"
#include "gateway/od_export.h"

namespace tvs::gateway {
namespace {

using protocol::CanFrame;
using protocol::canopen::Node;
using protocol::canopen::NodeCallbacks;
using Clock = std::chrono::steady_clock;

constexpr auto kReopenInterval = std::chrono::seconds(1);
constexpr int kMaxFramesPerWakeup = 256;  // then timers get their turn
constexpr int kRcvBufBytes = 1 << 20;     // capped by net.core.rmem_max

const char* StateName(protocol::canopen::NmtState s) {
  switch (s) {
    case protocol::canopen::NmtState::kInitialising:
      return "initialising";
    case protocol::canopen::NmtState::kStopped:
      return "stopped";
    case protocol::canopen::NmtState::kOperational:
      return "operational";
    case protocol::canopen::NmtState::kPreOperational:
      return "pre-operational";
  }
  return "unknown";
}

SocketCanBus::Options BusOptions() {
  SocketCanBus::Options o;
  o.rcvbuf_bytes = kRcvBufBytes;
  return o;
}

}  // namespace

Daemon::Daemon(const GatewayConfig& config) : config_(config) {}
Daemon::~Daemon() = default;

Result<std::unique_ptr<Daemon>, Daemon::StartError> Daemon::Create(const GatewayConfig& config) {
  if (config.backend != "none" && config.backend != "sim") {
    return Unexpected(StartError{
        kExitUsage,
        "backend '" + config.backend +
            "' is not available in this build yet (only 'none': communication only, and 'sim')"});
  }
  std::unique_ptr<Daemon> d(new Daemon(config));
  auto loop = EventLoop::Create();
  if (!loop)
    return Unexpected(StartError{kExitFailure, loop.error().Describe()});
  d->loop_ = std::move(loop).value();

  auto bus = SocketCanBus::Open(config.can_interface, BusOptions());
  if (!bus) {
    return Unexpected(StartError{kExitUnavailable, "CAN interface: " + bus.error().Describe()});
  }

  NodeCallbacks cb;
  Daemon* self = d.get();
  cb.send = [self](const CanFrame& f) { self->Send(f); };
  cb.on_nmt = [self](protocol::canopen::NmtState from,
                     protocol::canopen::NmtState to,
                     protocol::canopen::NmtReset reset) {
    Log(LogLevel::kInfo, "NMT state {}", StateName(to));
    if (self->drive_)
      self->drive_->OnNmt(from, to, reset);
    self->RefreshFilters();
  };
  cb.on_heartbeat = [self](const protocol::canopen::HeartbeatEvent& ev) {
    Log(LogLevel::kWarning, "heartbeat consumer event for node {}", static_cast<int>(ev.node_id));
    if (self->drive_)
      self->drive_->OnHeartbeat(ev);
  };
  if (!config.store_path.empty()) {
    const std::string path = config.store_path;
    cb.on_store = [path](std::span<const uint8_t> blob) {
      auto r = WriteFileAtomically(path, blob);
      if (!r) {
        Log(LogLevel::kError, "storing parameters failed: {}", r.error().Describe());
        return false;
      }
      Log(LogLevel::kInfo, "stored parameters in {} ({} bytes)", path, blob.size());
      return true;
    };
    cb.on_restore_defaults = [path] {
      if (::unlink(path.c_str()) < 0 && errno != ENOENT) {
        Log(LogLevel::kError,
            "restoring defaults failed: {}",
            LastSysError("unlink " + path).Describe());
        return false;
      }
      Log(LogLevel::kInfo, "stored parameters removed; defaults apply at the next reset");
      return true;
    };
  }
  auto node = CreateGatewayNode(config, std::move(cb));
  if (!node) {
    return Unexpected(StartError{kExitFailure, "object dictionary could not be built"});
  }
  d->node_ = std::move(node).value();

  if (config.backend == "sim") {
    // The simulated axis runs in-process in real time: the loop's deadline drives AdvanceTo.
    d->sim_ = std::make_unique<SimAxisBackend>(SimAxisBackend::Params{}, Clock::now());
    DriveConfig dc;
    dc.read_only_objects = config.read_only_objects;
    auto drive = Drive::Create(dc, *d->sim_);
    if (!drive) {
      return Unexpected(
          StartError{kExitFailure, "drive: " + std::string(lm629::Describe(drive.error()))});
    }
    d->drive_ = std::move(drive).value();
  }

  if (!config.store_path.empty()) {
    auto blob = ReadWholeFile(config.store_path);
    if (blob) {
      auto loaded = d->node_->LoadStoredParameters(blob.value());
      if (loaded) {
        Log(LogLevel::kInfo, "loaded stored parameters from {}", config.store_path);
      } else {
        Log(LogLevel::kWarning,
            "refused stored parameters in {} ({}); using defaults",
            config.store_path,
            Describe(loaded.error()));
      }
    } else if (blob.error().err != ENOENT) {
      Log(LogLevel::kWarning,
          "cannot read stored parameters: {}; using defaults",
          blob.error().Describe());
    }
  }

  if (auto r = d->AttachBus(std::move(bus).value()); !r) {
    return Unexpected(StartError{kExitFailure, r.error().Describe()});
  }
  d->loop_->OnDeadline([self] { self->OnDeadline(); });
  if (auto r = d->loop_->HandleSignals({SIGINT, SIGTERM},
                                       [self](int signo) {
                                         Log(LogLevel::kNotice, "signal {}: stopping", signo);
                                         self->loop_->Stop();
                                       });
      !r) {
    return Unexpected(StartError{kExitFailure, r.error().Describe()});
  }
  uint64_t watchdog_usec = 0;
  if (sd_watchdog_enabled(0, &watchdog_usec) > 0 && watchdog_usec > 0) {
    d->watchdog_period_ = std::chrono::microseconds(watchdog_usec / 2);
  }
  return d;
}

Result<void, SysError> Daemon::AttachBus(std::unique_ptr<SocketCanBus> bus) {
  bus_ = std::move(bus);
  tx_interest_ = false;
  filters_.clear();
  GW_TRY(loop_->Add(bus_->fd(), EPOLLIN, [this](uint32_t ev) { OnCanEvents(ev); }));
  RefreshFilters();
  return {};
}

int Daemon::Run() {
  const auto start = Clock::now();
  node_->Start(start);
  if (drive_)
    drive_->Attach(*node_, start);
  Log(LogLevel::kNotice,
      "node {} up on {} (backend {})",
      static_cast<int>(config_.node_id),
      config_.can_interface,
      drive_ ? config_.backend : std::string("none: communication only"));
  sd_notify(0, "READY=1\nSTATUS=CANopen node running");
  if (watchdog_period_.count() > 0)
    watchdog_at_ = Clock::now();
  ArmDeadline();
  auto r = loop_->Run();
  sd_notify(0, "STOPPING=1");
  Log(LogLevel::kNotice,
      "stopped: frames_in={} frames_out={} kernel_dropped={} lost_bus_down={} bus_errors={} "
      "reopens={} wakeups={}",
      stats_.frames_in,
      stats_.frames_out,
      bus_ ? bus_->kernel_dropped() : 0,
      stats_.frames_lost_bus_down,
      stats_.bus_errors,
      stats_.reopens,
      loop_->wakeups());
  if (!r) {
    Log(LogLevel::kError, "event loop failed: {}", r.error().Describe());
    return kExitFailure;
  }
  return kExitOk;
}

void Daemon::Send(const CanFrame& frame) {
  if (!bus_) {
    if (stats_.frames_lost_bus_down++ == 0) {
      Log(LogLevel::kWarning, "CAN interface down: frames are not sent until it returns");
    }
    return;
  }
  switch (bus_->Send(frame)) {
    case CanTxQueue::SendOutcome::kSent:
    case CanTxQueue::SendOutcome::kQueued:
      ++stats_.frames_out;
      break;
    case CanTxQueue::SendOutcome::kQueueFull:
      Log(LogLevel::kWarning, "CAN tx queue full: frame {} refused", protocol::ToString(frame));
      break;
    case CanTxQueue::SendOutcome::kFailed:
      ++stats_.frames_lost_bus_down;
      BusFailed(bus_->last_tx_error().value_or(SysError{EIO, "send"}));
      return;
  }
  UpdateTxInterest();
}

void Daemon::UpdateTxInterest() {
  if (!bus_ || bus_->tx_pending() == tx_interest_)
    return;
  tx_interest_ = bus_->tx_pending();
  (void)loop_->Modify(bus_->fd(), EPOLLIN | (tx_interest_ ? EPOLLOUT : 0u));
}

void Daemon::OnCanEvents(uint32_t events) {
  if ((events & EPOLLOUT) != 0 && bus_) {
    if (!bus_->FlushTx()) {
      BusFailed(bus_->last_tx_error().value_or(SysError{EIO, "send"}));
      return;
    }
    UpdateTxInterest();
  }
  for (int i = 0; i < kMaxFramesPerWakeup && bus_; ++i) {
    auto ev = bus_->Receive();
    if (!ev) {
      BusFailed(ev.error());
      return;
    }
    if (!ev.value())
      break;
    if (auto* f = std::get_if<ReceivedFrame>(&*ev.value())) {
      ++stats_.frames_in;
      const auto now = Clock::now();
      node_->OnFrame(f->frame, now);
      RunDrive(now);  // a controlword written by this frame acts before the next one
    } else if (auto* e = std::get_if<CanErrorReport>(&*ev.value())) {
      ++stats_.bus_errors;
      Log(LogLevel::kWarning, "CAN error on {}: {}", config_.can_interface, e->Describe());
    }
  }
  // An SDO write may have changed COB-IDs or heartbeat consumers.
  RefreshFilters();
  ArmDeadline();
}

void Daemon::RefreshFilters() {
  if (!bus_ || !node_)
    return;
  std::vector<CanFilter> wanted;
  for (uint32_t id : node_->ReceiveCanIds())
    wanted.push_back(CanFilter{id, 0x7FF, false});
  auto same = [](const CanFilter& a, const CanFilter& b) {
    return a.id == b.id && a.mask == b.mask && a.extended == b.extended;
  };
  if (std::equal(wanted.begin(), wanted.end(), filters_.begin(), filters_.end(), same))
    return;
  if (auto r = bus_->SetFilters(wanted); !r) {
    Log(LogLevel::kError, "cannot set CAN filters: {}", r.error().Describe());
    return;
  }
  filters_ = std::move(wanted);
}

void Daemon::BusFailed(const SysError& error) {
  Log(LogLevel::kError,
      "CAN interface {} failed: {}; retrying every {} s",
      config_.can_interface,
      error.Describe(),
      kReopenInterval.count());
  loop_->Remove(bus_->fd());
  bus_.reset();
  reopen_at_ = Clock::now() + kReopenInterval;
  ArmDeadline();
}

void Daemon::TryReopenBus() {
  auto bus = SocketCanBus::Open(config_.can_interface, BusOptions());
  if (!bus) {
    reopen_at_ = Clock::now() + kReopenInterval;
    return;
  }
  reopen_at_.reset();
  if (auto r = AttachBus(std::move(bus).value()); !r) {
    Log(LogLevel::kError, "CAN interface {}: {}", config_.can_interface, r.error().Describe());
    bus_.reset();
    reopen_at_ = Clock::now() + kReopenInterval;
    return;
  }
  ++stats_.reopens;
  Log(LogLevel::kNotice,
      "CAN interface {} is back ({} frames were not sent while down)",
      config_.can_interface,
      stats_.frames_lost_bus_down);
}

void Daemon::OnDeadline() {
  const auto now = Clock::now();
  if (reopen_at_ && now >= *reopen_at_)
    TryReopenBus();
  if (watchdog_at_ && now >= *watchdog_at_) {
    sd_notify(0, "WATCHDOG=1");
    watchdog_at_ = now + watchdog_period_;
  }
  RunDrive(now);
  node_->Tick(now);
  ArmDeadline();
}

void Daemon::RunDrive(EventLoop::TimePoint now) {
  if (sim_)
    sim_->AdvanceTo(now);
  if (drive_)
    drive_->Tick(now);
}

void Daemon::ArmDeadline() {
  EventLoop::TimePoint next = node_->NextDeadline();
  if (drive_)
    next = std::min(next, drive_->NextDeadline());
  if (sim_)
    next = std::min(next, sim_->NextDeadline());
  if (reopen_at_)
    next = std::min(next, *reopen_at_);
  if (watchdog_at_)
    next = std::min(next, *watchdog_at_);
  if (next == EventLoop::TimePoint::max()) {
    loop_->SetDeadline(std::nullopt);
  } else {
    loop_->SetDeadline(next);
  }
}

}  // namespace tvs::gateway
