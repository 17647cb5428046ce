#include "protocol/canopen/store.h"

#include "protocol/bytes.h"

namespace tvs::protocol::canopen {

std::string_view Describe(StoreError e) {
  switch (e) {
    case StoreError::kTooShort:
      return "stored parameters: file too short";
    case StoreError::kBadMagic:
      return "stored parameters: not a TVS parameter file (bad magic)";
    case StoreError::kUnsupportedVersion:
      return "stored parameters: unsupported format version";
    case StoreError::kBadLength:
      return "stored parameters: length does not match the file size";
    case StoreError::kBadCrc:
      return "stored parameters: CRC mismatch (corrupted)";
    case StoreError::kBadRecord:
      return "stored parameters: malformed record";
  }
  return "stored parameters: unknown error";
}

uint32_t StoreCrc32(std::span<const uint8_t> bytes) {
  uint32_t crc = 0xFFFFFFFFu;
  for (uint8_t b : bytes) {
    crc ^= b;
    for (int i = 0; i < 8; ++i)
      crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return crc ^ 0xFFFFFFFFu;
}

std::vector<uint8_t> SerializeStoredParameters(std::span<const StoredRecord> records) {
  GW_CHECK(records.size() <= 0xFFFF);
  std::vector<uint8_t> out(kStoreHeaderSize, 0);
  for (const StoredRecord& r : records) {
    GW_CHECK(r.value.size() <= 0xFF);
    uint8_t head[4];
    StoreLe16(head, r.index);
    head[2] = r.sub;
    head[3] = static_cast<uint8_t>(r.value.size());
    out.insert(out.end(), head, head + 4);
    out.insert(out.end(), r.value.begin(), r.value.end());
  }
  StoreLe32(&out[0], kStoreMagic);
  StoreLe16(&out[4], kStoreFormatVersion);
  StoreLe16(&out[6], static_cast<uint16_t>(records.size()));
  StoreLe32(&out[8], static_cast<uint32_t>(out.size() - kStoreHeaderSize));
  uint8_t crc[4];
  StoreLe32(crc, StoreCrc32(out));
  out.insert(out.end(), crc, crc + 4);
  return out;
}

Result<std::vector<StoredRecord>, StoreError> ParseStoredParameters(std::span<const uint8_t> blob) {
  if (blob.size() < kStoreHeaderSize + kStoreCrcSize)
    return Unexpected(StoreError::kTooShort);
  if (LoadLe32(&blob[0]) != kStoreMagic)
    return Unexpected(StoreError::kBadMagic);
  if (LoadLe16(&blob[4]) != kStoreFormatVersion) {
    return Unexpected(StoreError::kUnsupportedVersion);
  }
  const uint16_t count = LoadLe16(&blob[6]);
  const uint32_t length = LoadLe32(&blob[8]);
  if (static_cast<uint64_t>(length) + kStoreHeaderSize + kStoreCrcSize != blob.size()) {
    return Unexpected(StoreError::kBadLength);
  }
  const size_t crc_at = kStoreHeaderSize + length;
  if (StoreCrc32(blob.first(crc_at)) != LoadLe32(&blob[crc_at])) {
    return Unexpected(StoreError::kBadCrc);
  }
  std::vector<StoredRecord> records;
  size_t pos = kStoreHeaderSize;
  while (pos < crc_at) {
    if (crc_at - pos < 4)
      return Unexpected(StoreError::kBadRecord);
    StoredRecord r;
    r.index = LoadLe16(&blob[pos]);
    r.sub = blob[pos + 2];
    const size_t size = blob[pos + 3];
    pos += 4;
    if (crc_at - pos < size)
      return Unexpected(StoreError::kBadRecord);
    r.value.assign(blob.begin() + static_cast<std::ptrdiff_t>(pos),
                   blob.begin() + static_cast<std::ptrdiff_t>(pos + size));
    pos += size;
    records.push_back(std::move(r));
  }
  if (records.size() != count)
    return Unexpected(StoreError::kBadRecord);
  return records;
}

}  // namespace tvs::protocol::canopen
