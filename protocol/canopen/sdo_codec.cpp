#include "protocol/canopen/sdo_codec.h"

#include <algorithm>

#include "protocol/bytes.h"

namespace tvs::protocol::canopen {
namespace {

// Command specifier values (byte 0, bits 7-5) and fixed bytes, CiA 301 §7.2.4.3.
constexpr uint8_t kCsAbort = 0x80;
constexpr uint8_t kBlockAck = 0xA2;
constexpr uint8_t kBlockUploadStart = 0xA3;
constexpr uint8_t kBlockEndResp = 0xA1;

template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

CanFrame Frame(uint32_t cob_id, uint8_t cs) {
  CanFrame f;
  f.id = cob_id;
  f.len = 8;
  f.data[0] = cs;
  return f;
}

CanFrame Frame(uint32_t cob_id, uint8_t cs, uint16_t index, uint8_t sub) {
  CanFrame f = Frame(cob_id, cs);
  StoreLe16(&f.data[1], index);
  f.data[3] = sub;
  return f;
}

uint8_t Bit(bool b, int pos) { return static_cast<uint8_t>(b ? (1u << pos) : 0u); }

uint16_t Index(const CanFrame& f) { return LoadLe16(&f.data[1]); }

// Initiate frames with expedited data or a size: byte 0 = base | n<<2 | e<<1 | s.
CanFrame EncodeInitiate(uint32_t cob_id,
                        uint8_t base,
                        uint16_t index,
                        uint8_t sub,
                        bool expedited,
                        bool size_indicated,
                        uint32_t size,
                        const std::array<uint8_t, 4>& data) {
  uint8_t cs = base | Bit(expedited, 1) | Bit(size_indicated, 0);
  CanFrame f = Frame(cob_id, 0, index, sub);
  if (expedited) {
    if (size_indicated) {
      GW_CHECK(size >= 1 && size <= 4);
      cs |= static_cast<uint8_t>((4 - size) << 2);
      std::copy_n(data.begin(), size, &f.data[4]);
    } else {
      std::copy_n(data.begin(), 4, &f.data[4]);
    }
  } else if (size_indicated) {
    StoreLe32(&f.data[4], size);
  }
  f.data[0] = cs;
  return f;
}

CanFrame EncodeSegment(
    uint32_t cob_id, bool toggle, bool last, uint8_t len, const std::array<uint8_t, 7>& data) {
  GW_CHECK(len <= kSdoSegmentData);
  CanFrame f =
      Frame(cob_id, static_cast<uint8_t>(Bit(toggle, 4) | ((7 - len) << 1) | Bit(last, 0)));
  std::copy_n(data.begin(), len, &f.data[1]);
  return f;
}

CanFrame EncodeAbort(uint32_t cob_id, const SdoAbortTransfer& m) {
  CanFrame f = Frame(cob_id, kCsAbort, m.index, m.sub);
  StoreLe32(&f.data[4], static_cast<uint32_t>(m.code));
  return f;
}

CanFrame EncodeBlockAck(uint32_t cob_id, const SdoBlockAck& m) {
  CanFrame f = Frame(cob_id, kBlockAck);
  f.data[1] = m.ackseq;
  f.data[2] = m.block_size;
  return f;
}

CanFrame EncodeBlockEnd(uint32_t cob_id, uint8_t unused, uint16_t crc) {
  GW_CHECK(unused <= 7);  // 3 bits; 7 only for an empty transfer
  CanFrame f = Frame(cob_id, static_cast<uint8_t>(0xC1 | (unused << 2)));
  StoreLe16(&f.data[1], crc);
  return f;
}

SdoAbortTransfer DecodeAbort(const CanFrame& f) {
  return {Index(f), f.data[3], static_cast<SdoAbort>(LoadLe32(&f.data[4]))};
}

// Expedited/size fields of an initiate frame (download request or upload response).
struct InitiateFields {
  bool expedited;
  bool size_indicated;
  uint32_t size;
  std::array<uint8_t, 4> data;
};

InitiateFields DecodeInitiate(const CanFrame& f) {
  InitiateFields r{};
  const uint8_t cs = f.data[0];
  r.expedited = (cs & 0x02) != 0;
  r.size_indicated = (cs & 0x01) != 0;
  if (r.expedited) {
    // Bytes past the indicated size are padding: not copied, so the struct is canonical.
    r.size = r.size_indicated ? 4u - ((cs >> 2) & 0x03) : 4u;
    std::copy_n(&f.data[4], r.size, r.data.begin());
  } else {
    r.size = r.size_indicated ? LoadLe32(&f.data[4]) : 0;
  }
  return r;
}

struct SegmentFields {
  bool toggle;
  bool last;
  uint8_t len;
  std::array<uint8_t, 7> data;
};

SegmentFields DecodeSegment(const CanFrame& f) {
  SegmentFields r{};
  const uint8_t cs = f.data[0];
  r.toggle = (cs & 0x10) != 0;
  r.last = (cs & 0x01) != 0;
  r.len = static_cast<uint8_t>(7 - ((cs >> 1) & 0x07));
  std::copy_n(&f.data[1], r.len, r.data.begin());
  return r;
}

}  // namespace

CanFrame EncodeSdoRequest(uint32_t cob_id, const SdoRequest& request) {
  return std::visit(
      Overloaded{
          [&](const SdoDownloadInitiateReq& m) {
            return EncodeInitiate(
                cob_id, 0x20, m.index, m.sub, m.expedited, m.size_indicated, m.size, m.data);
          },
          [&](const SdoDownloadSegmentReq& m) {
            return EncodeSegment(cob_id, m.toggle, m.last, m.len, m.data);
          },
          [&](const SdoUploadInitiateReq& m) { return Frame(cob_id, 0x40, m.index, m.sub); },
          [&](const SdoUploadSegmentReq& m) {
            return Frame(cob_id, static_cast<uint8_t>(0x60 | Bit(m.toggle, 4)));
          },
          [&](const SdoAbortTransfer& m) { return EncodeAbort(cob_id, m); },
          [&](const SdoBlockDownloadInitiateReq& m) {
            CanFrame f = Frame(
                cob_id,
                static_cast<uint8_t>(0xC0 | Bit(m.crc_supported, 2) | Bit(m.size_indicated, 1)),
                m.index,
                m.sub);
            if (m.size_indicated)
              StoreLe32(&f.data[4], m.size);
            return f;
          },
          [&](const SdoBlockDownloadEndReq& m) { return EncodeBlockEnd(cob_id, m.unused, m.crc); },
          [&](const SdoBlockUploadInitiateReq& m) {
            CanFrame f =
                Frame(cob_id, static_cast<uint8_t>(0xA0 | Bit(m.crc_supported, 2)), m.index, m.sub);
            f.data[4] = m.block_size;
            f.data[5] = m.protocol_switch_threshold;
            return f;
          },
          [&](const SdoBlockUploadStartReq&) { return Frame(cob_id, kBlockUploadStart); },
          [&](const SdoBlockAck& m) { return EncodeBlockAck(cob_id, m); },
          [&](const SdoBlockUploadEndResp&) { return Frame(cob_id, kBlockEndResp); },
      },
      request);
}

CanFrame EncodeSdoResponse(uint32_t cob_id, const SdoResponse& response) {
  return std::visit(
      Overloaded{
          [&](const SdoDownloadInitiateResp& m) { return Frame(cob_id, 0x60, m.index, m.sub); },
          [&](const SdoDownloadSegmentResp& m) {
            return Frame(cob_id, static_cast<uint8_t>(0x20 | Bit(m.toggle, 4)));
          },
          [&](const SdoUploadInitiateResp& m) {
            return EncodeInitiate(
                cob_id, 0x40, m.index, m.sub, m.expedited, m.size_indicated, m.size, m.data);
          },
          [&](const SdoUploadSegmentResp& m) {
            return EncodeSegment(cob_id, m.toggle, m.last, m.len, m.data);
          },
          [&](const SdoAbortTransfer& m) { return EncodeAbort(cob_id, m); },
          [&](const SdoBlockDownloadInitiateResp& m) {
            CanFrame f =
                Frame(cob_id, static_cast<uint8_t>(0xA0 | Bit(m.crc_supported, 2)), m.index, m.sub);
            f.data[4] = m.block_size;
            return f;
          },
          [&](const SdoBlockAck& m) { return EncodeBlockAck(cob_id, m); },
          [&](const SdoBlockDownloadEndResp&) { return Frame(cob_id, kBlockEndResp); },
          [&](const SdoBlockUploadInitiateResp& m) {
            CanFrame f = Frame(
                cob_id,
                static_cast<uint8_t>(0xC0 | Bit(m.crc_supported, 2) | Bit(m.size_indicated, 1)),
                m.index,
                m.sub);
            if (m.size_indicated)
              StoreLe32(&f.data[4], m.size);
            return f;
          },
          [&](const SdoBlockUploadEndReq& m) { return EncodeBlockEnd(cob_id, m.unused, m.crc); },
      },
      response);
}

CanFrame EncodeSdoBlockSegment(uint32_t cob_id, const SdoBlockSegment& segment) {
  GW_CHECK(segment.seqno >= 1 && segment.seqno <= kSdoMaxBlockSize);
  CanFrame f = Frame(cob_id, static_cast<uint8_t>(Bit(segment.last, 7) | segment.seqno));
  std::copy(segment.data.begin(), segment.data.end(), &f.data[1]);
  return f;
}

Result<SdoRequest, SdoAbort> DecodeSdoRequest(const CanFrame& f) {
  const uint8_t cs = f.data[0];
  switch (cs >> 5) {
    case 0: {
      const SegmentFields s = DecodeSegment(f);
      return SdoRequest{SdoDownloadSegmentReq{s.toggle, s.last, s.len, s.data}};
    }
    case 1: {
      const InitiateFields i = DecodeInitiate(f);
      return SdoRequest{SdoDownloadInitiateReq{
          Index(f), f.data[3], i.expedited, i.size_indicated, i.size, i.data}};
    }
    case 2:
      return SdoRequest{SdoUploadInitiateReq{Index(f), f.data[3]}};
    case 3:
      return SdoRequest{SdoUploadSegmentReq{(cs & 0x10) != 0}};
    case 4:
      return SdoRequest{DecodeAbort(f)};
    case 5:
      switch (cs & 0x03) {
        case 0:
          return SdoRequest{SdoBlockUploadInitiateReq{
              Index(f), f.data[3], (cs & 0x04) != 0, f.data[4], f.data[5]}};
        case 1:
          return SdoRequest{SdoBlockUploadEndResp{}};
        case 2:
          return SdoRequest{SdoBlockAck{f.data[1], f.data[2]}};
        default:
          return SdoRequest{SdoBlockUploadStartReq{}};
      }
    case 6:
      if ((cs & 0x01) == 0) {
        const bool s = (cs & 0x02) != 0;
        return SdoRequest{SdoBlockDownloadInitiateReq{
            Index(f), f.data[3], (cs & 0x04) != 0, s, s ? LoadLe32(&f.data[4]) : 0u}};
      }
      return SdoRequest{
          SdoBlockDownloadEndReq{static_cast<uint8_t>((cs >> 2) & 0x07), LoadLe16(&f.data[1])}};
    default:
      return Unexpected(SdoAbort::kUnknownCommand);
  }
}

Result<SdoResponse, SdoAbort> DecodeSdoResponse(const CanFrame& f) {
  const uint8_t cs = f.data[0];
  switch (cs >> 5) {
    case 0: {
      const SegmentFields s = DecodeSegment(f);
      return SdoResponse{SdoUploadSegmentResp{s.toggle, s.last, s.len, s.data}};
    }
    case 1:
      return SdoResponse{SdoDownloadSegmentResp{(cs & 0x10) != 0}};
    case 2: {
      const InitiateFields i = DecodeInitiate(f);
      return SdoResponse{SdoUploadInitiateResp{
          Index(f), f.data[3], i.expedited, i.size_indicated, i.size, i.data}};
    }
    case 3:
      return SdoResponse{SdoDownloadInitiateResp{Index(f), f.data[3]}};
    case 4:
      return SdoResponse{DecodeAbort(f)};
    case 5:
      switch (cs & 0x03) {
        case 0:
          return SdoResponse{
              SdoBlockDownloadInitiateResp{Index(f), f.data[3], (cs & 0x04) != 0, f.data[4]}};
        case 1:
          return SdoResponse{SdoBlockDownloadEndResp{}};
        case 2:
          return SdoResponse{SdoBlockAck{f.data[1], f.data[2]}};
        default:
          return Unexpected(SdoAbort::kUnknownCommand);
      }
    case 6:
      if ((cs & 0x01) == 0) {
        const bool s = (cs & 0x02) != 0;
        return SdoResponse{SdoBlockUploadInitiateResp{
            Index(f), f.data[3], (cs & 0x04) != 0, s, s ? LoadLe32(&f.data[4]) : 0u}};
      }
      return SdoResponse{
          SdoBlockUploadEndReq{static_cast<uint8_t>((cs >> 2) & 0x07), LoadLe16(&f.data[1])}};
    default:
      return Unexpected(SdoAbort::kUnknownCommand);
  }
}

SdoBlockSegment DecodeSdoBlockSegment(const CanFrame& f) {
  SdoBlockSegment s;
  s.seqno = f.data[0] & 0x7F;
  s.last = (f.data[0] & 0x80) != 0;
  std::copy_n(&f.data[1], 7, s.data.begin());
  return s;
}

uint16_t SdoBlockCrc(std::span<const uint8_t> data, uint16_t crc) {
  for (uint8_t byte : data) {
    crc = static_cast<uint16_t>(crc ^ (byte << 8));
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x1021)
                           : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

SdoDownloadInitiateReq MakeExpeditedDownload(uint16_t index,
                                             uint8_t sub,
                                             std::span<const uint8_t> data) {
  GW_CHECK(!data.empty() && data.size() <= kSdoExpeditedMax);
  SdoDownloadInitiateReq m{index, sub, true, true, static_cast<uint32_t>(data.size()), {}};
  std::copy(data.begin(), data.end(), m.data.begin());
  return m;
}

SdoUploadInitiateResp MakeExpeditedUploadResp(uint16_t index,
                                              uint8_t sub,
                                              std::span<const uint8_t> data) {
  GW_CHECK(!data.empty() && data.size() <= kSdoExpeditedMax);
  SdoUploadInitiateResp m{index, sub, true, true, static_cast<uint32_t>(data.size()), {}};
  std::copy(data.begin(), data.end(), m.data.begin());
  return m;
}

}  // namespace tvs::protocol::canopen
