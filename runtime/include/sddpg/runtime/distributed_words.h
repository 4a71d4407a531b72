// Whole results between ranks, for the tools that spread independent work
// (nav-eval's episodes, sddpgc verify's inferences) over the ranks of a
// DistributedContext: each rank packs its results into 32-bit words
// (WordWriter), rank 0 gathers every rank's words in rank order
// (GatherWords) and unpacks them (WordReader), and the ranks agree on one
// status so that an error on any rank ends every rank the same way without
// leaving one waiting in a collective (AgreeOnStatus).
//
// Every function here is collective: every rank calls it, in the same order.
#ifndef SDDPG_RUNTIME_DISTRIBUTED_WORDS_H_
#define SDDPG_RUNTIME_DISTRIBUTED_WORDS_H_

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/runtime/distributed_context.h"

namespace sddpg::runtime {

// Appends values as words. Doubles keep their bits (two words), so the
// values rank 0 reads back are the ones the rank computed.
class WordWriter {
 public:
  void U32(std::uint32_t v) { words_.push_back(v); }
  void U64(std::uint64_t v);
  void I32(std::int32_t v) { words_.push_back(static_cast<std::uint32_t>(v)); }
  void F64(double v);
  void Text(const std::string& s);  // length, then 4 bytes a word
  std::vector<std::uint32_t>& words() { return words_; }

 private:
  std::vector<std::uint32_t> words_;
};

// Reads what a WordWriter wrote, in the same order. Reading past the end is
// a DataLoss status from ok(): the words came from another process of the
// same build, so it means a bug, but it must not read out of bounds.
class WordReader {
 public:
  explicit WordReader(std::span<const std::uint32_t> words) : words_(words) {}
  std::uint32_t U32();
  std::uint64_t U64();
  std::int32_t I32() { return static_cast<std::int32_t>(U32()); }
  double F64();
  std::string Text();
  bool at_end() const { return at_ == words_.size(); }
  Status status() const;

 private:
  std::span<const std::uint32_t> words_;
  std::size_t at_ = 0;
  bool overrun_ = false;
};

// Rank 0 receives every rank's `mine` (any length per rank, its own first);
// the other ranks receive an empty vector.
std::vector<std::vector<std::uint32_t>> GatherWords(DistributedContext& context,
                                                    std::span<const std::uint32_t> mine);

// Rank 0's `words` to every rank (any length; the others' input is replaced).
void BroadcastWords(DistributedContext& context, std::vector<std::uint32_t>* words);

// The first non-OK status in rank order (code and message), or OK, returned
// alike on every rank: a rank that failed alone (a file it could not read)
// is reported by rank 0, and every rank then stops together.
Status AgreeOnStatus(DistributedContext& context, const Status& mine);

// Status as words and back (code, then the message).
void WriteStatus(WordWriter& out, const Status& status);
Status ReadStatus(WordReader& in);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_DISTRIBUTED_WORDS_H_
