#include "protocol/canopen/sdo_server.h"

#include <algorithm>
#include <utility>

#include "protocol/bytes.h"

namespace tvs::protocol::canopen {
namespace {

template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

constexpr uint8_t kAbortCs = 0x80;

}  // namespace

SdoServer::SdoServer(ObjectDictionary& od, SdoServerConfig config, Sink sink)
    : od_(od), config_(config), sink_(std::move(sink)) {
  GW_CHECK(config_.node_id >= 1 && config_.node_id <= 127);
  GW_CHECK(config_.block_size >= 1 && config_.block_size <= kSdoMaxBlockSize);
}

void SdoServer::Reset() {
  state_ = SdoServerState::kIdle;
  buffer_.clear();
  entry_ = nullptr;
}

void SdoServer::set_node_id(uint8_t node_id) {
  GW_CHECK(node_id >= 1 && node_id <= 127);
  config_.node_id = node_id;
  Reset();
}

void SdoServer::Send(const SdoResponse& response) {
  sink_(EncodeSdoResponse(response_cob_id(), response));
}

void SdoServer::Abort(uint16_t index, uint8_t sub, SdoAbort code) {
  Send(SdoAbortTransfer{index, sub, code});
  Reset();
}

bool SdoServer::OnFrame(const CanFrame& frame, TimePoint now) {
  if (frame.id != request_cob_id() || frame.extended || frame.rtr)
    return false;
  if (frame.len != 8)
    return true;  // CiA 301: SDO frames are 8 bytes; drop, no answer
  last_activity_ = now;

  // In a block download sub-block every frame is a segment (they carry no command
  // specifier), except a client abort: 0x80 would be seqno 0, which is never valid.
  if (state_ == SdoServerState::kDownloadBlockSubBlock && frame.data[0] != kAbortCs) {
    OnBlockSegment(frame);
    return true;
  }

  auto decoded = DecodeSdoRequest(frame);
  if (!decoded.has_value()) {
    if (state_ == SdoServerState::kIdle) {
      Abort(LoadLe16(&frame.data[1]), frame.data[3], decoded.error());
    } else {
      AbortTransfer(decoded.error());
    }
    return true;
  }

  const SdoServerState state = state_;
  auto unexpected = [&] {
    if (state == SdoServerState::kIdle) {
      Abort(LoadLe16(&frame.data[1]), frame.data[3], SdoAbort::kUnknownCommand);
    } else {
      AbortTransfer(SdoAbort::kUnknownCommand);
    }
  };
  std::visit(Overloaded{
                 [&](const SdoAbortTransfer&) { Reset(); },
                 [&](const SdoDownloadInitiateReq& m) { OnDownloadInitiate(m); },
                 [&](const SdoUploadInitiateReq& m) { OnUploadInitiate(m); },
                 [&](const SdoBlockDownloadInitiateReq& m) { OnBlockDownloadInitiate(m); },
                 [&](const SdoBlockUploadInitiateReq& m) { OnBlockUploadInitiate(m); },
                 [&](const SdoDownloadSegmentReq& m) {
                   if (state != SdoServerState::kDownloadSegmentReq)
                     return unexpected();
                   OnDownloadSegment(m);
                 },
                 [&](const SdoUploadSegmentReq& m) {
                   if (state != SdoServerState::kUploadSegmentReq)
                     return unexpected();
                   OnUploadSegment(m);
                 },
                 [&](const SdoBlockDownloadEndReq& m) {
                   if (state != SdoServerState::kDownloadBlockEndReq)
                     return unexpected();
                   OnBlockDownloadEnd(m);
                 },
                 [&](const SdoBlockUploadStartReq&) {
                   if (state != SdoServerState::kUploadBlockStartReq)
                     return unexpected();
                   SendSubBlock();
                 },
                 [&](const SdoBlockAck& m) {
                   if (state != SdoServerState::kUploadBlockAck)
                     return unexpected();
                   OnBlockUploadAck(m);
                 },
                 [&](const SdoBlockUploadEndResp&) {
                   if (state != SdoServerState::kUploadBlockEndResp)
                     return unexpected();
                   Reset();
                 },
             },
             decoded.value());
  return true;
}

void SdoServer::Tick(TimePoint now) {
  if (state_ == SdoServerState::kIdle)
    return;
  if (now - last_activity_ >= config_.timeout)
    AbortTransfer(SdoAbort::kTimeout);
}

std::optional<TimePoint> SdoServer::NextDeadline() const {
  if (state_ == SdoServerState::kIdle)
    return std::nullopt;
  return last_activity_ + config_.timeout;
}

// ---- Download (client writes) -----------------------------------------------------------

Result<const OdEntry*, SdoAbort> SdoServer::StartDownload(uint16_t index,
                                                          uint8_t sub,
                                                          bool size_indicated,
                                                          uint32_t size) {
  Reset();
  index_ = index;
  sub_ = sub;
  GW_TRY_ASSIGN(const OdEntry* e, od_.Lookup(index, sub));
  if (!IsWritable(e->access))
    return Unexpected(SdoAbort::kReadOnly);
  if (size_indicated) {
    if (IsNumeric(e->type) && size != FixedSize(e->type))
      return Unexpected(SdoAbort::kTypeMismatch);
    if (size > MaxSize(*e))
      return Unexpected(SdoAbort::kLengthTooHigh);
  }
  entry_ = e;
  size_indicated_ = size_indicated;
  size_ = size;
  return e;
}

void SdoServer::OnDownloadInitiate(const SdoDownloadInitiateReq& m) {
  auto started = StartDownload(m.index, m.sub, m.size_indicated, m.size);
  if (!started.has_value())
    return Abort(m.index, m.sub, started.error());
  const OdEntry& e = *started.value();
  if (m.expedited) {
    size_t len = m.size;
    if (!m.size_indicated) {
      if (IsNumeric(e.type)) {
        len = FixedSize(e.type);
      } else if (e.type == OdDataType::kVisibleString) {
        len = static_cast<size_t>(std::find(m.data.begin(), m.data.end(), 0) - m.data.begin());
      }
    }
    auto written = od_.Write(m.index, m.sub, std::span<const uint8_t>(m.data.data(), len));
    if (!written.has_value())
      return Abort(m.index, m.sub, written.error());
    Send(SdoDownloadInitiateResp{m.index, m.sub});
    return Reset();
  }
  toggle_ = false;
  state_ = SdoServerState::kDownloadSegmentReq;
  Send(SdoDownloadInitiateResp{m.index, m.sub});
}

void SdoServer::OnDownloadSegment(const SdoDownloadSegmentReq& m) {
  if (m.toggle != toggle_)
    return AbortTransfer(SdoAbort::kToggleBit);
  buffer_.insert(buffer_.end(), m.data.begin(), m.data.begin() + m.len);
  if (buffer_.size() > MaxSize(*entry_))
    return AbortTransfer(SdoAbort::kLengthTooHigh);
  const SdoDownloadSegmentResp ok{m.toggle};
  toggle_ = !toggle_;
  if (m.last)
    return FinishDownload(ok);
  Send(ok);
}

void SdoServer::FinishDownload(const SdoResponse& ok) {
  if (size_indicated_ && buffer_.size() != size_)
    return AbortTransfer(SdoAbort::kTypeMismatch);
  auto written = od_.Write(index_, sub_, buffer_);
  if (!written.has_value())
    return AbortTransfer(written.error());
  Send(ok);
  Reset();
}

void SdoServer::OnBlockDownloadInitiate(const SdoBlockDownloadInitiateReq& m) {
  auto started = StartDownload(m.index, m.sub, m.size_indicated, m.size);
  if (!started.has_value())
    return Abort(m.index, m.sub, started.error());
  crc_ = m.crc_supported;
  block_size_ = config_.block_size;
  seqno_ = 0;
  last_received_ = false;
  state_ = SdoServerState::kDownloadBlockSubBlock;
  Send(SdoBlockDownloadInitiateResp{m.index, m.sub, true, block_size_});
}

void SdoServer::OnBlockSegment(const CanFrame& frame) {
  const SdoBlockSegment s = DecodeSdoBlockSegment(frame);
  if (s.seqno == seqno_ + 1 && s.seqno <= block_size_) {
    buffer_.insert(buffer_.end(), s.data.begin(), s.data.end());
    seqno_ = s.seqno;
    last_received_ = s.last;
    // The last segment may carry up to 6 padding bytes (n arrives with the end message).
    if (buffer_.size() > MaxSize(*entry_) + (kSdoSegmentData - 1)) {
      return AbortTransfer(SdoAbort::kLengthTooHigh);
    }
  }
  if (s.seqno < block_size_ && !s.last)
    return;
  Send(SdoBlockAck{seqno_, block_size_});
  seqno_ = 0;
  if (last_received_)
    state_ = SdoServerState::kDownloadBlockEndReq;
}

void SdoServer::OnBlockDownloadEnd(const SdoBlockDownloadEndReq& m) {
  // The last segment held 7 - n data bytes; an empty transfer sends one segment with n = 7.
  if (m.unused > buffer_.size() || m.unused > kSdoSegmentData) {
    return AbortTransfer(SdoAbort::kTypeMismatch);
  }
  buffer_.resize(buffer_.size() - m.unused);
  if (size_indicated_ && buffer_.size() != size_)
    return AbortTransfer(SdoAbort::kTypeMismatch);
  if (crc_ && SdoBlockCrc(buffer_) != m.crc)
    return AbortTransfer(SdoAbort::kCrcError);
  FinishDownload(SdoBlockDownloadEndResp{});
}

// ---- Upload (client reads) --------------------------------------------------------------

void SdoServer::OnUploadInitiate(const SdoUploadInitiateReq& m) {
  Reset();
  // Into buffer_, whose capacity stays: an upload allocates nothing.
  auto read = od_.ReadInto(m.index, m.sub, buffer_);
  if (!read.has_value())
    return Abort(m.index, m.sub, read.error());
  index_ = m.index;
  sub_ = m.sub;
  SendUploadInitiate();
}

void SdoServer::SendUploadInitiate() {
  if (!buffer_.empty() && buffer_.size() <= kSdoExpeditedMax) {
    Send(MakeExpeditedUploadResp(index_, sub_, buffer_));
    return Reset();
  }
  offset_ = 0;
  toggle_ = false;
  state_ = SdoServerState::kUploadSegmentReq;
  Send(SdoUploadInitiateResp{index_, sub_, false, true, static_cast<uint32_t>(buffer_.size()), {}});
}

void SdoServer::OnUploadSegment(const SdoUploadSegmentReq& m) {
  if (m.toggle != toggle_)
    return AbortTransfer(SdoAbort::kToggleBit);
  const size_t len = std::min(kSdoSegmentData, buffer_.size() - offset_);
  SdoUploadSegmentResp r{m.toggle, offset_ + len == buffer_.size(), static_cast<uint8_t>(len), {}};
  std::copy_n(buffer_.begin() + static_cast<std::ptrdiff_t>(offset_), len, r.data.begin());
  offset_ += len;
  toggle_ = !toggle_;
  Send(r);
  if (r.last)
    Reset();
}

void SdoServer::OnBlockUploadInitiate(const SdoBlockUploadInitiateReq& m) {
  Reset();
  if (m.block_size < 1 || m.block_size > kSdoMaxBlockSize) {
    return Abort(m.index, m.sub, SdoAbort::kInvalidBlockSize);
  }
  auto read = od_.ReadInto(m.index, m.sub, buffer_);
  if (!read.has_value())
    return Abort(m.index, m.sub, read.error());
  index_ = m.index;
  sub_ = m.sub;
  if (m.protocol_switch_threshold != 0 && buffer_.size() <= m.protocol_switch_threshold) {
    return SendUploadInitiate();
  }
  crc_ = m.crc_supported;
  block_size_ = m.block_size;
  offset_ = 0;
  state_ = SdoServerState::kUploadBlockStartReq;
  Send(SdoBlockUploadInitiateResp{index_, sub_, true, true, static_cast<uint32_t>(buffer_.size())});
}

void SdoServer::SendSubBlock() {
  size_t pos = offset_;
  sent_ = 0;
  bool last = false;
  while (sent_ < block_size_ && !last) {
    SdoBlockSegment s;
    s.seqno = ++sent_;
    const size_t len = std::min(kSdoSegmentData, buffer_.size() - pos);
    std::copy_n(buffer_.begin() + static_cast<std::ptrdiff_t>(pos), len, s.data.begin());
    pos += len;
    last = s.last = (pos == buffer_.size());
    sink_(EncodeSdoBlockSegment(response_cob_id(), s));
  }
  state_ = SdoServerState::kUploadBlockAck;
}

void SdoServer::OnBlockUploadAck(const SdoBlockAck& m) {
  if (m.ackseq > sent_)
    return AbortTransfer(SdoAbort::kInvalidSequence);
  if (m.block_size < 1 || m.block_size > kSdoMaxBlockSize) {
    return AbortTransfer(SdoAbort::kInvalidBlockSize);
  }
  const size_t acked_end = offset_ + size_t{m.ackseq} * kSdoSegmentData;
  block_size_ = m.block_size;
  // Done when the segment holding the last byte was acknowledged (an empty value still
  // travels as one segment, so it needs ackseq >= 1).
  if (m.ackseq > 0 && acked_end >= buffer_.size()) {
    const size_t in_last = buffer_.size() - (offset_ + size_t{m.ackseq - 1u} * kSdoSegmentData);
    state_ = SdoServerState::kUploadBlockEndResp;
    Send(SdoBlockUploadEndReq{static_cast<uint8_t>(kSdoSegmentData - in_last),
                              crc_ ? SdoBlockCrc(buffer_) : uint16_t{0}});
    return;
  }
  offset_ = acked_end;
  SendSubBlock();
}

}  // namespace tvs::protocol::canopen
