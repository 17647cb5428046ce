#include "protocol/canopen/sdo_client.h"

#include <algorithm>
#include <utility>
#include <variant>

namespace tvs::protocol::canopen {

SdoClient::SdoClient(SdoClientConfig config, Sink sink) : config_(config), sink_(std::move(sink)) {}

void SdoClient::StartUpload(uint16_t index, uint8_t sub, TimePoint now) {
  GW_CHECK(!busy());
  result_.reset();
  index_ = index;
  sub_ = sub;
  buffer_.clear();
  size_indicated_ = false;
  size_ = 0;
  toggle_ = false;
  state_ = SdoClientState::kUploadInitiateResp;
  Send(SdoUploadInitiateReq{.index = index, .sub = sub}, now);
}

void SdoClient::StartDownload(uint16_t index,
                              uint8_t sub,
                              std::span<const uint8_t> data,
                              TimePoint now) {
  GW_CHECK(!busy());
  result_.reset();
  index_ = index;
  sub_ = sub;
  buffer_.assign(data.begin(), data.end());
  offset_ = 0;
  toggle_ = false;
  last_sent_ = false;
  state_ = SdoClientState::kDownloadInitiateResp;
  if (!data.empty() && data.size() <= kSdoExpeditedMax) {
    offset_ = data.size();
    Send(MakeExpeditedDownload(index, sub, data), now);
    return;
  }
  Send(SdoDownloadInitiateReq{.index = index,
                              .sub = sub,
                              .expedited = false,
                              .size_indicated = true,
                              .size = static_cast<uint32_t>(data.size())},
       now);
}

void SdoClient::StartBlockUpload(uint16_t index, uint8_t sub, TimePoint now, uint8_t block_size) {
  GW_CHECK(!busy());
  GW_CHECK(block_size >= 1 && block_size <= kSdoMaxBlockSize);
  result_.reset();
  index_ = index;
  sub_ = sub;
  buffer_.clear();
  size_indicated_ = false;
  size_ = 0;
  toggle_ = false;
  block_size_ = block_size;
  seqno_ = 0;
  state_ = SdoClientState::kBlockUploadInitiateResp;
  Send(SdoBlockUploadInitiateReq{.index = index,
                                 .sub = sub,
                                 .crc_supported = true,
                                 .block_size = block_size,
                                 .protocol_switch_threshold = 0},
       now);
}

void SdoClient::StartBlockDownload(uint16_t index,
                                   uint8_t sub,
                                   std::span<const uint8_t> data,
                                   TimePoint now) {
  GW_CHECK(!busy());
  result_.reset();
  index_ = index;
  sub_ = sub;
  buffer_.assign(data.begin(), data.end());
  offset_ = 0;
  sub_block_start_ = 0;
  sent_ = 0;
  state_ = SdoClientState::kBlockDownloadInitiateResp;
  Send(SdoBlockDownloadInitiateReq{.index = index,
                                   .sub = sub,
                                   .crc_supported = true,
                                   .size_indicated = true,
                                   .size = static_cast<uint32_t>(data.size())},
       now);
}

bool SdoClient::OnFrame(const CanFrame& frame, TimePoint now) {
  if (frame.extended || frame.rtr || frame.id != SdoResponseCobId(config_.node_id)) {
    return false;
  }
  if (frame.len != 8 || !busy()) {
    return true;
  }
  // Sub-block segments carry no command specifier; 0x80 (c = 1, seqno 0) is an abort.
  if (state_ == SdoClientState::kBlockUploadSubBlock && frame.data[0] != 0x80) {
    OnBlockUploadSegment(frame, now);
    return true;
  }
  auto decoded = DecodeSdoResponse(frame);
  if (!decoded.has_value()) {
    Fail(SdoAbort::kUnknownCommand, true);
    return true;
  }
  const SdoResponse& response = decoded.value();
  if (const auto* abort = std::get_if<SdoAbortTransfer>(&response)) {
    Fail(abort->code, false);
    return true;
  }
  switch (state_) {
    case SdoClientState::kUploadInitiateResp:
      if (const auto* m = std::get_if<SdoUploadInitiateResp>(&response)) {
        OnUploadInitiate(*m, now);
        return true;
      }
      break;
    case SdoClientState::kUploadSegmentResp:
      if (const auto* m = std::get_if<SdoUploadSegmentResp>(&response)) {
        OnUploadSegment(*m, now);
        return true;
      }
      break;
    case SdoClientState::kDownloadInitiateResp:
      if (const auto* m = std::get_if<SdoDownloadInitiateResp>(&response)) {
        OnDownloadInitiate(*m, now);
        return true;
      }
      break;
    case SdoClientState::kDownloadSegmentResp:
      if (const auto* m = std::get_if<SdoDownloadSegmentResp>(&response)) {
        OnDownloadSegment(*m, now);
        return true;
      }
      break;
    case SdoClientState::kBlockDownloadInitiateResp:
      if (const auto* m = std::get_if<SdoBlockDownloadInitiateResp>(&response)) {
        OnBlockDownloadInitiate(*m, now);
        return true;
      }
      break;
    case SdoClientState::kBlockDownloadAck:
      if (const auto* m = std::get_if<SdoBlockAck>(&response)) {
        OnBlockDownloadAck(*m, now);
        return true;
      }
      break;
    case SdoClientState::kBlockDownloadEndResp:
      if (std::holds_alternative<SdoBlockDownloadEndResp>(response)) {
        Finish(std::vector<uint8_t>{});
        return true;
      }
      break;
    case SdoClientState::kBlockUploadInitiateResp:
      if (const auto* m = std::get_if<SdoBlockUploadInitiateResp>(&response)) {
        OnBlockUploadInitiate(*m, now);
        return true;
      }
      if (const auto* m = std::get_if<SdoUploadInitiateResp>(&response)) {
        OnUploadInitiate(*m, now);  // the server switched to a plain upload
        return true;
      }
      break;
    case SdoClientState::kBlockUploadEnd:
      if (const auto* m = std::get_if<SdoBlockUploadEndReq>(&response)) {
        OnBlockUploadEnd(*m, now);
        return true;
      }
      break;
    case SdoClientState::kBlockUploadSubBlock:  // handled above
    case SdoClientState::kIdle:
      break;
  }
  Fail(SdoAbort::kUnknownCommand, true);
  return true;
}

void SdoClient::Tick(TimePoint now) {
  if (busy() && now >= deadline_) {
    Fail(SdoAbort::kTimeout, true);
  }
}

std::optional<TimePoint> SdoClient::NextDeadline() const {
  if (!busy()) {
    return std::nullopt;
  }
  return deadline_;
}

void SdoClient::Abort(SdoAbort code) {
  if (busy()) {
    Fail(code, true);
  }
}

std::optional<SdoTransferResult> SdoClient::TakeResult() {
  std::optional<SdoTransferResult> r = std::move(result_);
  result_.reset();
  return r;
}

void SdoClient::Send(const SdoRequest& request, TimePoint now) {
  deadline_ = now + config_.timeout;
  sink_(EncodeSdoRequest(SdoRequestCobId(config_.node_id), request));
}

void SdoClient::Finish(SdoTransferResult result) {
  state_ = SdoClientState::kIdle;
  result_ = std::move(result);
  if (completion_) {
    completion_(*result_);
  }
}

void SdoClient::Fail(SdoAbort code, bool send_abort) {
  if (send_abort) {
    sink_(EncodeSdoRequest(SdoRequestCobId(config_.node_id),
                           SdoAbortTransfer{.index = index_, .sub = sub_, .code = code}));
  }
  Finish(Unexpected(code));
}

void SdoClient::OnUploadInitiate(const SdoUploadInitiateResp& m, TimePoint now) {
  if (m.index != index_ || m.sub != sub_) {
    Fail(SdoAbort::kParameterIncompatible, true);
    return;
  }
  if (m.expedited) {
    // Without the size indicated (0x42) CiA 301 leaves the length to the object: all 4.
    const size_t n = m.size_indicated ? std::min<size_t>(m.size, kSdoExpeditedMax) : 4;
    Finish(std::vector<uint8_t>(m.data.begin(), m.data.begin() + static_cast<ptrdiff_t>(n)));
    return;
  }
  size_indicated_ = m.size_indicated;
  size_ = m.size;
  toggle_ = false;
  state_ = SdoClientState::kUploadSegmentResp;
  Send(SdoUploadSegmentReq{.toggle = false}, now);
}

void SdoClient::OnUploadSegment(const SdoUploadSegmentResp& m, TimePoint now) {
  if (m.toggle != toggle_) {
    Fail(SdoAbort::kToggleBit, true);
    return;
  }
  buffer_.insert(buffer_.end(), m.data.begin(), m.data.begin() + m.len);
  if (size_indicated_ && buffer_.size() > size_) {
    Fail(SdoAbort::kTypeMismatch, true);
    return;
  }
  if (m.last) {
    if (size_indicated_ && buffer_.size() != size_) {
      Fail(SdoAbort::kTypeMismatch, true);
      return;
    }
    Finish(std::move(buffer_));
    buffer_.clear();
    return;
  }
  toggle_ = !toggle_;
  Send(SdoUploadSegmentReq{.toggle = toggle_}, now);
}

void SdoClient::OnDownloadInitiate(const SdoDownloadInitiateResp& m, TimePoint now) {
  if (m.index != index_ || m.sub != sub_) {
    Fail(SdoAbort::kParameterIncompatible, true);
    return;
  }
  if (offset_ == buffer_.size() && !buffer_.empty()) {  // expedited: done
    Finish(std::vector<uint8_t>{});
    return;
  }
  toggle_ = false;
  SendNextDownloadSegment(now);
}

void SdoClient::OnDownloadSegment(const SdoDownloadSegmentResp& m, TimePoint now) {
  if (m.toggle != toggle_) {
    Fail(SdoAbort::kToggleBit, true);
    return;
  }
  if (last_sent_) {
    Finish(std::vector<uint8_t>{});
    return;
  }
  toggle_ = !toggle_;
  SendNextDownloadSegment(now);
}

void SdoClient::SendNextDownloadSegment(TimePoint now) {
  SdoDownloadSegmentReq seg;
  seg.toggle = toggle_;
  const size_t n = std::min(kSdoSegmentData, buffer_.size() - offset_);
  std::copy_n(buffer_.begin() + static_cast<ptrdiff_t>(offset_), n, seg.data.begin());
  seg.len = static_cast<uint8_t>(n);
  offset_ += n;
  seg.last = offset_ == buffer_.size();
  last_sent_ = seg.last;
  state_ = SdoClientState::kDownloadSegmentResp;
  Send(seg, now);
}

void SdoClient::OnBlockDownloadInitiate(const SdoBlockDownloadInitiateResp& m, TimePoint now) {
  if (m.index != index_ || m.sub != sub_) {
    Fail(SdoAbort::kParameterIncompatible, true);
    return;
  }
  if (m.block_size < 1 || m.block_size > kSdoMaxBlockSize) {
    Fail(SdoAbort::kInvalidBlockSize, true);
    return;
  }
  crc_ = m.crc_supported;
  block_size_ = m.block_size;
  SendSubBlock(now);
}

void SdoClient::SendSubBlock(TimePoint now) {
  sub_block_start_ = offset_;
  sent_ = 0;
  // Every sub-block is sent at once; the timeout runs from its last segment.
  do {
    SdoBlockSegment seg;
    seg.seqno = static_cast<uint8_t>(sent_ + 1);
    const size_t n = std::min(kSdoSegmentData, buffer_.size() - offset_);
    std::copy_n(buffer_.begin() + static_cast<ptrdiff_t>(offset_), n, seg.data.begin());
    offset_ += n;
    seg.last = offset_ == buffer_.size();
    ++sent_;
    deadline_ = now + config_.timeout;
    sink_(EncodeSdoBlockSegment(SdoRequestCobId(config_.node_id), seg));
    if (seg.last) {
      break;
    }
  } while (sent_ < block_size_);
  state_ = SdoClientState::kBlockDownloadAck;
}

void SdoClient::OnBlockDownloadAck(const SdoBlockAck& m, TimePoint now) {
  if (m.ackseq > sent_) {
    Fail(SdoAbort::kInvalidSequence, true);
    return;
  }
  if (m.block_size < 1 || m.block_size > kSdoMaxBlockSize) {
    Fail(SdoAbort::kInvalidBlockSize, true);
    return;
  }
  block_size_ = m.block_size;
  const size_t confirmed =
      std::min(buffer_.size(), sub_block_start_ + size_t{m.ackseq} * kSdoSegmentData);
  const bool all_acked = m.ackseq == sent_ && offset_ == buffer_.size();
  if (!all_acked) {
    offset_ = confirmed;  // repeat from the first segment the server did not take
    SendSubBlock(now);
    return;
  }
  // n = bytes of the last segment without data (7 for an empty transfer).
  const size_t tail = buffer_.size() % kSdoSegmentData;
  const uint8_t unused =
      static_cast<uint8_t>(buffer_.empty() ? kSdoSegmentData : (tail == 0 ? 0 : 7 - tail));
  state_ = SdoClientState::kBlockDownloadEndResp;
  Send(SdoBlockDownloadEndReq{.unused = unused, .crc = crc_ ? SdoBlockCrc(buffer_) : uint16_t{0}},
       now);
}

void SdoClient::OnBlockUploadInitiate(const SdoBlockUploadInitiateResp& m, TimePoint now) {
  if (m.index != index_ || m.sub != sub_) {
    Fail(SdoAbort::kParameterIncompatible, true);
    return;
  }
  crc_ = m.crc_supported;
  size_indicated_ = m.size_indicated;
  size_ = m.size;
  seqno_ = 0;
  state_ = SdoClientState::kBlockUploadSubBlock;
  Send(SdoBlockUploadStartReq{}, now);
}

void SdoClient::OnBlockUploadSegment(const CanFrame& frame, TimePoint now) {
  const SdoBlockSegment seg = DecodeSdoBlockSegment(frame);
  const bool in_sequence = seg.seqno == seqno_ + 1;
  if (in_sequence) {
    seqno_ = seg.seqno;
    buffer_.insert(buffer_.end(), seg.data.begin(), seg.data.end());
    deadline_ = now + config_.timeout;
  }
  if (in_sequence && seg.last) {
    state_ = SdoClientState::kBlockUploadEnd;
    Send(SdoBlockAck{.ackseq = seqno_, .block_size = block_size_}, now);
    return;
  }
  if (seg.seqno >= block_size_ || (seg.last && !in_sequence)) {
    // End of the sub-block: ack what arrived in sequence; the server repeats the rest.
    const uint8_t ackseq = seqno_;
    seqno_ = 0;
    Send(SdoBlockAck{.ackseq = ackseq, .block_size = block_size_}, now);
  }
}

void SdoClient::OnBlockUploadEnd(const SdoBlockUploadEndReq& m, TimePoint now) {
  if (m.unused > kSdoSegmentData || m.unused > buffer_.size()) {
    Fail(SdoAbort::kUnknownCommand, true);
    return;
  }
  buffer_.resize(buffer_.size() - m.unused);
  if (size_indicated_ && buffer_.size() != size_) {
    Fail(SdoAbort::kTypeMismatch, true);
    return;
  }
  if (crc_ && SdoBlockCrc(buffer_) != m.crc) {
    Fail(SdoAbort::kCrcError, true);
    return;
  }
  sink_(EncodeSdoRequest(SdoRequestCobId(config_.node_id), SdoBlockUploadEndResp{}));
  (void)now;
  Finish(std::move(buffer_));
  buffer_.clear();
}

}  // namespace tvs::protocol::canopen
