#include "sddpg/runtime/distributed_words.h"

#include <bit>
#include <cstring>
#include <numeric>

#include "sddpg/base/text_format.h"

namespace sddpg::runtime {

void WordWriter::U64(std::uint64_t v) {
  words_.push_back(static_cast<std::uint32_t>(v));
  words_.push_back(static_cast<std::uint32_t>(v >> 32));
}

void WordWriter::F64(double v) { U64(std::bit_cast<std::uint64_t>(v)); }

void WordWriter::Text(const std::string& s) {
  U32(static_cast<std::uint32_t>(s.size()));
  const std::size_t first = words_.size();
  words_.resize(first + (s.size() + 3) / 4, 0);
  if (!s.empty()) std::memcpy(words_.data() + first, s.data(), s.size());
}

std::uint32_t WordReader::U32() {
  if (at_ >= words_.size()) {
    overrun_ = true;
    return 0;
  }
  return words_[at_++];
}

std::uint64_t WordReader::U64() {
  const std::uint64_t low = U32();
  return low | (std::uint64_t{U32()} << 32);
}

double WordReader::F64() { return std::bit_cast<double>(U64()); }

std::string WordReader::Text() {
  const std::size_t size = U32();
  const std::size_t words = (size + 3) / 4;
  if (words > words_.size() - at_) {
    overrun_ = true;
    at_ = words_.size();
    return std::string();
  }
  std::string s(size, '\0');
  if (size > 0) std::memcpy(s.data(), words_.data() + at_, size);
  at_ += words;
  return s;
}

Status WordReader::status() const {
  if (!overrun_) return OkStatus();
  return DataLossError(
      Cat("a rank's results ended after ", words_.size(), " words, before all were read"));
}

std::vector<std::vector<std::uint32_t>> GatherWords(DistributedContext& context,
                                                    std::span<const std::uint32_t> mine) {
  const auto ranks = static_cast<std::size_t>(context.size());
  const bool leader = context.rank() == 0;
  const auto my_size = static_cast<std::uint32_t>(mine.size());
  std::vector<std::uint32_t> sizes(leader ? ranks : 0);
  std::vector<int> ones(ranks, 1), slot(ranks);
  std::iota(slot.begin(), slot.end(), 0);
  context.Gather(std::span<const std::uint32_t>(&my_size, 1), sizes, ones, slot);
  std::vector<int> count(ranks, 0), offset(ranks, 0);
  std::size_t total = 0;
  if (leader) {
    for (std::size_t r = 0; r < ranks; ++r) {
      count[r] = static_cast<int>(sizes[r]);
      offset[r] = static_cast<int>(total);
      total += sizes[r];
    }
  }
  std::vector<std::uint32_t> all(total);
  context.Gather(mine, all, count, offset);
  std::vector<std::vector<std::uint32_t>> out;
  if (!leader) return out;
  for (std::size_t r = 0; r < ranks; ++r) {
    out.emplace_back(all.begin() + offset[r], all.begin() + offset[r] + count[r]);
  }
  return out;
}

void BroadcastWords(DistributedContext& context, std::vector<std::uint32_t>* words) {
  std::uint32_t size = static_cast<std::uint32_t>(words->size());
  context.Broadcast(std::span<std::uint32_t>(&size, 1));
  words->resize(size);
  if (size > 0) context.Broadcast(*words);
}

void WriteStatus(WordWriter& out, const Status& status) {
  out.U32(static_cast<std::uint32_t>(status.code()));
  out.Text(status.message());
}

Status ReadStatus(WordReader& in) {
  const std::uint32_t code = in.U32();
  std::string message = in.Text();
  if (code == 0) return OkStatus();
  if (code > static_cast<std::uint32_t>(StatusCode::kInternal)) {
    return InternalError(Cat("a rank sent status code ", code));
  }
  return Status(static_cast<StatusCode>(code), std::move(message));
}

Status AgreeOnStatus(DistributedContext& context, const Status& mine) {
  if (context.size() < 2) return mine;
  WordWriter out;
  WriteStatus(out, mine);
  const std::vector<std::vector<std::uint32_t>> all = GatherWords(context, out.words());
  WordWriter first;
  if (context.rank() == 0) {
    Status chosen;
    for (std::size_t r = 0; r < all.size() && chosen.ok(); ++r) {
      WordReader in(all[r]);
      chosen = ReadStatus(in);
      if (!in.status().ok()) chosen = in.status();
      if (!chosen.ok() && r > 0) chosen = chosen.WithContext(Cat("MPI rank ", r));
    }
    WriteStatus(first, chosen);
  }
  BroadcastWords(context, &first.words());
  WordReader in(first.words());
  return ReadStatus(in);
}

}  // namespace sddpg::runtime
