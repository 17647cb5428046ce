#include "protocol/canopen/object_dictionary.h"

#include <algorithm>
#include <cmath>

namespace tvs::protocol::canopen {
namespace {

struct Range {
  double low;
  double high;
};

// The values a numeric type can hold. REAL32: no range check beyond the limits.
std::optional<Range> TypeRange(OdDataType type) {
  switch (type) {
    case OdDataType::kBoolean:
      return Range{0, 1};
    case OdDataType::kInteger8:
      return Range{-128, 127};
    case OdDataType::kUnsigned8:
      return Range{0, 255};
    case OdDataType::kInteger16:
      return Range{-32768, 32767};
    case OdDataType::kUnsigned16:
      return Range{0, 65535};
    case OdDataType::kInteger32:
      return Range{-2147483648.0, 2147483647.0};
    case OdDataType::kUnsigned32:
      return Range{0, 4294967295.0};
    default:
      return std::nullopt;
  }
}

Unexpected<OdBuildProblem> Problem(OdBuildError error, const OdEntry& e) {
  return Unexpected(OdBuildProblem{error, e.index, e.sub});
}

Result<void, OdBuildProblem> CheckEntry(const OdEntry& e) {
  if (e.name.empty())
    return Problem(OdBuildError::kMissingName, e);
  if (e.object_type == OdObjectType::kVar && e.sub != 0) {
    return Problem(OdBuildError::kVarWithSubIndex, e);
  }
  if (IsVariableSize(e.type)) {
    if (e.low_limit || e.high_limit)
      return Problem(OdBuildError::kLimitsOnNonNumeric, e);
    if (e.capacity != 0 && e.default_string.size() > e.capacity) {
      return Problem(OdBuildError::kDefaultTooLong, e);
    }
    return {};
  }
  if (!e.default_string.empty())
    return Problem(OdBuildError::kDefaultTooLong, e);
  if (e.low_limit && e.high_limit && *e.low_limit > *e.high_limit) {
    return Problem(OdBuildError::kLimitsInverted, e);
  }
  const double d = e.default_value;
  if ((e.low_limit && d < *e.low_limit) || (e.high_limit && d > *e.high_limit)) {
    return Problem(OdBuildError::kDefaultOutOfRange, e);
  }
  if (auto range = TypeRange(e.type); range && (d < range->low || d > range->high)) {
    return Problem(OdBuildError::kDefaultOutOfRange, e);
  }
  return {};
}

// Checks the rows [first, last) of one index (sorted by sub).
Result<void, OdBuildProblem> CheckObject(std::span<const OdEntry> rows) {
  const OdEntry& head = rows.front();
  for (const OdEntry& e : rows) {
    if (e.object_type != head.object_type)
      return Problem(OdBuildError::kObjectTypeMismatch, e);
  }
  if (head.object_type == OdObjectType::kVar)
    return {};
  if (head.sub != 0)
    return Problem(OdBuildError::kMissingSubZero, head);
  if (head.type != OdDataType::kUnsigned8)
    return Problem(OdBuildError::kSubZeroNotUnsigned8, head);
  if (head.object_name.empty())
    return Problem(OdBuildError::kMissingName, head);
  if (head.default_value != rows.back().sub) {
    return Problem(OdBuildError::kHighestSubMismatch, head);
  }
  return {};
}

}  // namespace

Result<ObjectDictionary, OdBuildProblem> ObjectDictionary::Build(
    std::initializer_list<std::span<const OdEntry>> parts, uint8_t node_id) {
  ObjectDictionary od;
  for (std::span<const OdEntry> part : parts) {
    od.entries_.insert(od.entries_.end(), part.begin(), part.end());
  }
  std::stable_sort(od.entries_.begin(), od.entries_.end(), OdKeyLess);
  for (size_t i = 0; i < od.entries_.size(); ++i) {
    const OdEntry& e = od.entries_[i];
    if (i > 0 && !OdKeyLess(od.entries_[i - 1], e))
      return Problem(OdBuildError::kDuplicate, e);
    GW_TRY(CheckEntry(e));
  }
  for (size_t first = 0; first < od.entries_.size();) {
    size_t last = first;
    while (last < od.entries_.size() && od.entries_[last].index == od.entries_[first].index) {
      ++last;
    }
    GW_TRY(CheckObject(std::span<const OdEntry>(od.entries_).subspan(first, last - first)));
    first = last;
  }
  GW_CHECK(IsSortedByIndexAndSub(od.entries_));

  od.keys_.reserve(od.entries_.size());
  for (const OdEntry& e : od.entries_)
    od.keys_.push_back(static_cast<uint32_t>(e.index) << 8 | e.sub);
  od.slots_.resize(od.entries_.size());
  size_t offset = 0;
  for (size_t i = 0; i < od.entries_.size(); ++i) {
    od.slots_[i].offset = offset;
    od.slots_[i].capacity = MaxSize(od.entries_[i]);
    offset += od.slots_[i].capacity;
  }
  od.store_.assign(offset, 0);
  od.RestoreDefaults(node_id);
  return od;
}

size_t ObjectDictionary::PositionOf(uint16_t index, uint8_t sub) const {
  const uint32_t key = static_cast<uint32_t>(index) << 8 | sub;
  auto it = std::lower_bound(keys_.begin(), keys_.end(), key);
  if (it == keys_.end() || *it != key)
    return entries_.size();
  return static_cast<size_t>(it - keys_.begin());
}

size_t ObjectDictionary::CheckedPosition(uint16_t index, uint8_t sub) const {
  const size_t pos = PositionOf(index, sub);
  GW_CHECK(pos < entries_.size());
  return pos;
}

const OdEntry* ObjectDictionary::Find(uint16_t index, uint8_t sub) const {
  const size_t pos = PositionOf(index, sub);
  return pos < entries_.size() ? &entries_[pos] : nullptr;
}

bool ObjectDictionary::HasIndex(uint16_t index) const {
  const uint32_t key = static_cast<uint32_t>(index) << 8;
  auto it = std::lower_bound(keys_.begin(), keys_.end(), key);
  return it != keys_.end() && (*it >> 8) == index;
}

Result<const OdEntry*, SdoAbort> ObjectDictionary::Lookup(uint16_t index, uint8_t sub) const {
  if (const OdEntry* e = Find(index, sub))
    return e;
  return Unexpected(HasIndex(index) ? SdoAbort::kNoSubIndex : SdoAbort::kNoObject);
}

Result<OdBytes, SdoAbort> ObjectDictionary::Read(uint16_t index, uint8_t sub) const {
  OdBytes value;
  GW_TRY(ReadInto(index, sub, value));
  return value;
}

Result<void, SdoAbort> ObjectDictionary::ReadInto(uint16_t index,
                                                  uint8_t sub,
                                                  OdBytes& value) const {
  GW_TRY_ASSIGN(const OdEntry* e, Lookup(index, sub));
  if (!IsReadable(e->access))
    return Unexpected(SdoAbort::kWriteOnly);
  const Slot& slot = slots_[static_cast<size_t>(e - entries_.data())];
  const auto begin = store_.begin() + static_cast<std::ptrdiff_t>(slot.offset);
  value.assign(begin, begin + static_cast<std::ptrdiff_t>(slot.length));
  if (slot.read_hook)
    GW_TRY(slot.read_hook(*e, value));
  return {};
}

Result<size_t, SdoAbort> ObjectDictionary::ReadTo(const OdEntry& entry,
                                                  std::span<uint8_t> out) const {
  const size_t pos = static_cast<size_t>(&entry - entries_.data());
  GW_CHECK(pos < entries_.size());
  if (!IsReadable(entry.access))
    return Unexpected(SdoAbort::kWriteOnly);
  const Slot& slot = slots_[pos];
  const auto begin = store_.begin() + static_cast<std::ptrdiff_t>(slot.offset);
  if (!slot.read_hook) {
    std::copy_n(begin, std::min(slot.length, out.size()), out.begin());
    return slot.length;
  }
  hook_scratch_.assign(begin, begin + static_cast<std::ptrdiff_t>(slot.length));
  GW_TRY(slot.read_hook(entry, hook_scratch_));
  std::copy_n(hook_scratch_.begin(), std::min(hook_scratch_.size(), out.size()), out.begin());
  return hook_scratch_.size();
}

Result<void, SdoAbort> ObjectDictionary::Write(uint16_t index,
                                               uint8_t sub,
                                               std::span<const uint8_t> data) {
  GW_TRY_ASSIGN(const OdEntry* e, Lookup(index, sub));
  if (!IsWritable(e->access))
    return Unexpected(SdoAbort::kReadOnly);
  Slot& slot = slots_[static_cast<size_t>(e - entries_.data())];
  // A fixed-size object given any other length is "length of service parameter does not
  // match" (0x06070010), as EPOS answers and issue #5 asks; 0x06070012 is kept for data
  // that overflows a variable-size object.
  if (IsNumeric(e->type) && data.size() != slot.capacity)
    return Unexpected(SdoAbort::kTypeMismatch);
  if (data.size() > slot.capacity)
    return Unexpected(SdoAbort::kLengthTooHigh);
  if (IsNumeric(e->type)) {
    const double v = DecodeOdNumber(e->type, data.data());
    if (e->type == OdDataType::kBoolean && v > 1)
      return Unexpected(SdoAbort::kInvalidValue);
    if (std::isnan(v))
      return Unexpected(SdoAbort::kInvalidValue);
    if (e->high_limit && v > *e->high_limit)
      return Unexpected(SdoAbort::kValueTooHigh);
    if (e->low_limit && v < *e->low_limit)
      return Unexpected(SdoAbort::kValueTooLow);
  }
  if (index >= 0x2000)
    ++application_writes_;  // past the dictionary's checks: the hook sees it even if it refuses
  if (slot.write_hook)
    GW_TRY(slot.write_hook(*e, data));
  std::copy(data.begin(), data.end(), store_.begin() + static_cast<std::ptrdiff_t>(slot.offset));
  slot.length = data.size();
  return {};
}

void ObjectDictionary::SetReadHook(uint16_t index, uint8_t sub, OdReadHook hook) {
  slots_[CheckedPosition(index, sub)].read_hook = std::move(hook);
}

void ObjectDictionary::SetWriteHook(uint16_t index, uint8_t sub, OdWriteHook hook) {
  slots_[CheckedPosition(index, sub)].write_hook = std::move(hook);
}

void ObjectDictionary::SetDefault(size_t pos, uint8_t node_id) {
  const OdEntry& e = entries_[pos];
  Slot& slot = slots_[pos];
  uint8_t* out = store_.data() + slot.offset;
  if (IsNumeric(e.type)) {
    EncodeOdNumber(e.type, e.default_value + (e.default_adds_node_id ? node_id : 0), out);
    slot.length = slot.capacity;
    return;
  }
  std::fill(out, out + slot.capacity, uint8_t{0});
  std::copy(e.default_string.begin(), e.default_string.end(), out);
  slot.length = e.default_string.size();
}

void ObjectDictionary::RestoreDefaults(uint8_t node_id, uint16_t first_index, uint16_t last_index) {
  for (size_t i = 0; i < entries_.size(); ++i) {
    if (entries_[i].index >= first_index && entries_[i].index <= last_index) {
      SetDefault(i, node_id);
    }
  }
}

std::span<const uint8_t> ObjectDictionary::GetBytes(uint16_t index, uint8_t sub) const {
  const Slot& slot = slots_[CheckedPosition(index, sub)];
  return std::span<const uint8_t>(store_).subspan(slot.offset, slot.length);
}

void ObjectDictionary::SetBytes(uint16_t index, uint8_t sub, std::span<const uint8_t> data) {
  const size_t pos = CheckedPosition(index, sub);
  Slot& slot = slots_[pos];
  if (IsNumeric(entries_[pos].type)) {
    GW_CHECK(data.size() == slot.capacity);
  } else {
    GW_CHECK(data.size() <= slot.capacity);
  }
  std::copy(data.begin(), data.end(), store_.begin() + static_cast<std::ptrdiff_t>(slot.offset));
  slot.length = data.size();
}

}  // namespace tvs::protocol::canopen
