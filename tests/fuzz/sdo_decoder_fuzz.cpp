// Fuzz target for the SDO codec and both SDO state machines (each decoder has a fuzz target that
// also runs as a plain test).
//
// Input: byte 0 picks what the SDO client starts (bit 7: upload, else a download of
// byte0 % 24 bytes; bit 5: as a block transfer; bit 6: restart uploads when one ends),
// byte 1 the time step between frames; the rest is cut into 8-byte frame payloads.
// Properties, each checked with __builtin_trap() so libFuzzer and the replay main both stop:
//   1. the decoders never crash, for any 8 bytes (DecodeSdoRequest, DecodeSdoResponse,
//      DecodeSdoBlockSegment);
//   2. decode(encode(x)) == x for every message a decoder accepts (requests, responses and
//      block segments with seqno 1..127 re-encoded with the codec's own encoders: the
//      encoders' GW_CHECK preconditions must hold for everything the decoders produce);
//   3. SdoClient (as 0x585 answers) and SdoServer (as 0x605 requests) take every frame
//      without crashing, and the client always ends idle with a result after its timeout.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "protocol/canopen/object_dictionary.h"
#include "protocol/canopen/sdo_client.h"
#include "protocol/canopen/sdo_codec.h"
#include "protocol/canopen/sdo_server.h"

namespace {

namespace canopen = tvs::protocol::canopen;
using tvs::protocol::CanFrame;

void Require(bool ok) {
  if (!ok) {
    __builtin_trap();
  }
}

constexpr canopen::OdEntry kTable[] = {
    {.index = 0x1000,
     .name = "Device type",
     .access = canopen::OdAccess::kConst,
     .default_value = 0x00020192},
    {.index = 0x1008,
     .name = "Manufacturer device name",
     .type = canopen::OdDataType::kVisibleString,
     .access = canopen::OdAccess::kConst,
     .default_string = "TVS LM629 gateway v1"},
    {.index = 0x1017,
     .name = "Producer heartbeat time",
     .type = canopen::OdDataType::kUnsigned16,
     .access = canopen::OdAccess::kRw},
    {.index = 0x2001,
     .name = "Blob",
     .type = canopen::OdDataType::kDomain,
     .access = canopen::OdAccess::kRw,
     .capacity = 200},
};

void CheckCodec(const CanFrame& f) {
  if (auto req = canopen::DecodeSdoRequest(f); req.has_value()) {
    auto again = canopen::DecodeSdoRequest(canopen::EncodeSdoRequest(f.id, req.value()));
    Require(again.has_value() && again.value() == req.value());
  }
  if (auto resp = canopen::DecodeSdoResponse(f); resp.has_value()) {
    auto again = canopen::DecodeSdoResponse(canopen::EncodeSdoResponse(f.id, resp.value()));
    Require(again.has_value() && again.value() == resp.value());
  }
  // A block segment always decodes; seqno 0 is the receiver's to reject (sdo_codec.h), and
  // the encoder's precondition is seqno 1..127, so only those are re-encoded.
  const canopen::SdoBlockSegment seg = canopen::DecodeSdoBlockSegment(f);
  if (seg.seqno >= 1 && seg.seqno <= canopen::kSdoMaxBlockSize) {
    Require(canopen::DecodeSdoBlockSegment(canopen::EncodeSdoBlockSegment(f.id, seg)) == seg);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const canopen::ObjectDictionary kOd = canopen::ObjectDictionary::Build({kTable}).value();
  if (size < 2) {
    return 0;
  }
  const uint8_t mode = data[0];
  const int step_ms = data[1] % 64;
  data += 2;
  size -= 2;

  canopen::ObjectDictionary od = kOd;
  std::vector<CanFrame> sent;
  canopen::SdoServer server(
      od, canopen::SdoServerConfig{.node_id = 5}, [&](const CanFrame& f) { sent.push_back(f); });
  canopen::SdoClient client(canopen::SdoClientConfig{.node_id = 5},
                            [&](const CanFrame& f) { sent.push_back(f); });
  const canopen::TimePoint t0{};
  const bool block = (mode & 0x20) != 0;
  if (mode & 0x80) {
    if (block) {
      client.StartBlockUpload(0x1008, 0, t0, static_cast<uint8_t>(1 + mode % 4));
    } else {
      client.StartUpload(0x1008, 0, t0);
    }
  } else {
    std::vector<uint8_t> value(mode % 24, 0x5A);
    if (block) {
      client.StartBlockDownload(0x2001, 0, value, t0);
    } else {
      client.StartDownload(0x2001, 0, value, t0);
    }
  }

  int ms = 0;
  for (size_t off = 0; off + 8 <= size; off += 8) {
    CanFrame f;
    f.len = 8;
    std::memcpy(f.data.data(), data + off, 8);
    f.id = 0x585;
    CheckCodec(f);
    ms += step_ms;
    const canopen::TimePoint now = t0 + std::chrono::milliseconds(ms);
    Require(client.OnFrame(f, now));
    client.Tick(now);
    f.id = 0x605;
    Require(server.OnFrame(f, now));
    server.Tick(now);
    if (client.done() && (mode & 0x40)) {  // restart to reach deeper states
      client.TakeResult();
      client.StartUpload(0x1008, 0, now);
    }
  }
  const canopen::TimePoint end = t0 + std::chrono::milliseconds(ms + 1000);
  client.Tick(end);
  Require(!client.busy() && client.done());
  server.Tick(end);
  return 0;
}
