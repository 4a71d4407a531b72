// Internal to the pickle reader (formats/pickle_*.cc); not installed.
//
// The restricted unpickler is one state machine (`Unpickler`) whose member
// functions live in three files, one per concern:
//   pickle_codecs.cc     decoding of opcode arguments: decimal and two's-
//                        complement ints, protocol-0 string escapes, UTF-8 and
//                        latin-1 text
//   pickle_callables.cc  the allow-list of globals and the C++ implementations
//                        of its entries (numpy arrays and dtypes, OrderedDict,
//                        _codecs.encode, torch storages and tensors), BUILD
//   pickle_machine.cc    the opcode loop, the stack, the memo and containers
// This header holds what they share: the machine's state and its inline
// input, resource and stack helpers, and the text helpers more than one
// file uses.
#ifndef SDDPG_FORMATS_PICKLE_INTERNAL_H_
#define SDDPG_FORMATS_PICKLE_INTERNAL_H_

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <variant>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/base/text_format.h"
#include "sddpg/formats/pickle.h"

namespace sddpg::formats::pickle_internal {

using Value = decltype(PyObject::value);

// Names and strings from the input, made safe and short for an error message.
std::string Printable(std::string_view s, std::size_t max_len = 80);

// The opcode's pickletools name ("BINUNICODE"), or "opcode 0x.." if unknown.
std::string OpName(std::uint8_t op);

// Text helpers (pickle_codecs.cc). std::string values hold UTF-8.
std::string Latin1ToUtf8(std::string_view bytes);
// str.encode('latin1'): false if a character is above U+00FF.
bool Utf8ToLatin1(std::string_view text, std::vector<std::uint8_t>* out);
// Strips spaces, tabs and carriage returns at both ends (protocol-0 lines).
std::string_view Trim(std::string_view s);

// Memo indices are chosen by the input; mixing them keeps crafted indices
// from piling into one bucket of the memo's hash table.
struct MixHash {
  std::size_t operator()(std::uint64_t x) const {
    x += 0x9e3779b97f4a7c15ULL;  // splitmix64 finalizer
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return static_cast<std::size_t>(x ^ (x >> 31));
  }
};

// ---------------------------------------------------------------------------
// Bookkeeping kept beside the objects, keyed by address. Every object gets a
// fresh entry (or loses a stale one) when it is created, so an address reused
// after an object died never inherits old facts.
struct ObjectInfo {
  std::uint32_t height = 0;    // containers nested below, 0 for leaves
  bool frozen = false;         // placed inside a container: no more mutation
  bool is_set = false;         // a PyList standing for a set
  bool pending_array = false;  // made by _reconstruct, not yet filled by BUILD
  bool storage = false;        // a persistent id's storage, not yet a tensor
  bool hash_known = false;
  std::size_t hash = 0;  // cached for tuples used as dict keys
  // For dicts under construction: key hash -> item index, so SETITEMS is not
  // quadratic. Dropped when the dict is frozen.
  std::unique_ptr<std::unordered_multimap<std::size_t, std::size_t>> index;
};

inline bool NeedsInfo(const Value& v) {
  return std::holds_alternative<PyList>(v) || std::holds_alternative<PyDict>(v) ||
         std::holds_alternative<PyTuple>(v) || std::holds_alternative<NdArray>(v) ||
         std::holds_alternative<TorchTensorRef>(v);
}

class Unpickler {
 public:
  Unpickler(std::span<const std::uint8_t> data, const PickleLimits& limits)
      : data_(data), limits_(limits) {}

  StatusOr<PickleResult> Run();

 private:
  // --- errors ---------------------------------------------------------------
  Status Corrupt(const std::string& what) const {
    return DataLossError(Cat(OpName(op_), " at byte ", op_pos_, ": ", what));
  }
  Status Truncated(std::uint64_t needed) const {
    return OutOfRangeError(Cat("truncated at byte ", data_.size(), " while reading ", OpName(op_),
                               " (opcode at byte ", op_pos_, " needs ", needed, " more bytes, ",
                               data_.size() - pos_, " remain)"));
  }
  Status Refuse(std::string_view module, std::string_view name, std::string_view how = "") const {
    return PermissionDeniedError(Cat("refusing to load: pickle calls ", Printable(module), ".",
                                     Printable(name), how, " (", OpName(op_), " at byte ", op_pos_,
                                     "; only numpy arrays, OrderedDict and torch "
                                     "tensors are allowed)"));
  }

  // --- input ----------------------------------------------------------------
  StatusOr<std::span<const std::uint8_t>> Take(std::uint64_t n) {
    if (n > data_.size() - pos_) return Truncated(n);
    auto s = data_.subspan(pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::size_t>(n);
    return s;
  }
  StatusOr<std::uint64_t> ReadUInt(int nbytes) {
    ASSIGN_OR_RETURN(auto b, Take(nbytes));
    std::uint64_t v = 0;
    for (int i = nbytes - 1; i >= 0; --i) v = (v << 8) | b[i];
    return v;
  }
  StatusOr<std::string_view> ReadLine() {
    const auto* begin = data_.data() + pos_;
    const auto* nl =
        static_cast<const std::uint8_t*>(std::memchr(begin, '\n', data_.size() - pos_));
    if (nl == nullptr) {
      return OutOfRangeError(Cat("truncated at byte ", data_.size(), " while reading ", OpName(op_),
                                 " (opcode at byte ", op_pos_, ": no end of line)"));
    }
    std::string_view line(reinterpret_cast<const char*>(begin), nl - begin);
    pos_ += line.size() + 1;
    return line;
  }
  StatusOr<std::uint64_t> ReadLength(int nbytes, bool is_signed) {
    ASSIGN_OR_RETURN(std::uint64_t n, ReadUInt(nbytes));
    if (is_signed && (n & 0x80000000u) != 0) {
      return Corrupt(Cat("negative length ", static_cast<std::int32_t>(n)));
    }
    return n;
  }

  // --- resources ------------------------------------------------------------
  Status Charge(std::uint64_t bytes) {
    if (bytes > limits_.max_total_bytes || total_bytes_ > limits_.max_total_bytes - bytes) {
      return ResourceExhaustedError(Cat(OpName(op_), " at byte ", op_pos_,
                                        ": the pickle's strings, bytes and arrays "
                                        "exceed the limit of ",
                                        limits_.max_total_bytes,
                                        " bytes (PickleLimits::"
                                        "max_total_bytes)"));
    }
    total_bytes_ += bytes;
    return OkStatus();
  }
  StatusOr<PyRef> New(Value v) {
    if (++objects_ > limits_.max_objects) {
      return ResourceExhaustedError(Cat(OpName(op_), " at byte ", op_pos_, ": more than ",
                                        limits_.max_objects,
                                        " objects (PickleLimits::max_objects)"));
    }
    const bool needs_info = NeedsInfo(v);
    auto obj = std::make_shared<PyObject>();
    obj->value = std::move(v);
    if (needs_info) {
      info_[obj.get()] = ObjectInfo{};
    } else if (!info_.empty()) {
      info_.erase(obj.get());
    }
    return obj;
  }
  ObjectInfo* InfoOf(const PyRef& p) {
    auto it = info_.find(p.get());
    return it == info_.end() ? nullptr : &it->second;
  }
  std::uint32_t HeightOf(const PyRef& p) {
    const ObjectInfo* i = InfoOf(p);
    return i == nullptr ? 0 : i->height;
  }
  // `child` is placed inside `container`: freeze it and raise the height.
  Status Adopt(ObjectInfo& container, const PyRef& child) {
    const std::uint32_t h = HeightOf(child) + 1;
    if (h > limits_.max_nesting_depth) {
      return ResourceExhaustedError(
          Cat(OpName(op_), " at byte ", op_pos_, ": containers nested deeper than ",
              limits_.max_nesting_depth, " (PickleLimits::max_nesting_depth)"));
    }
    container.height = std::max(container.height, h);
    if (ObjectInfo* ci = InfoOf(child)) {
      ci->frozen = true;
      ci->index.reset();
    }
    return OkStatus();
  }

  // --- stack ----------------------------------------------------------------
  std::size_t Available() const { return stack_.size() - (marks_.empty() ? 0 : marks_.back()); }
  Status Push(PyRef p) {
    if (stack_.size() >= limits_.max_objects) {
      return ResourceExhaustedError(Cat(OpName(op_), " at byte ", op_pos_, ": stack deeper than ",
                                        limits_.max_objects, " (PickleLimits::max_objects)"));
    }
    stack_.push_back(std::move(p));
    return OkStatus();
  }
  Status PushNew(Value v) {
    ASSIGN_OR_RETURN(PyRef p, New(std::move(v)));
    return Push(std::move(p));
  }
  Status Underflow(std::size_t needed) const {
    return Corrupt(Cat("stack underflow: needs ", needed, " values, ", Available(), " available",
                       marks_.empty() ? "" : " above the last MARK"));
  }
  StatusOr<PyRef> Pop() {
    if (Available() == 0) return Underflow(1);
    PyRef p = std::move(stack_.back());
    stack_.pop_back();
    return p;
  }
  StatusOr<PyRef*> Top() {
    if (Available() == 0) return Underflow(1);
    return &stack_.back();
  }
  StatusOr<std::vector<PyRef>> PopMark() {
    if (marks_.empty()) return Corrupt("no MARK on the stack");
    const std::size_t base = marks_.back();
    marks_.pop_back();
    std::vector<PyRef> items(std::make_move_iterator(stack_.begin() + base),
                             std::make_move_iterator(stack_.end()));
    stack_.resize(base);
    return items;
  }

  // --- opcode families --------------------------------------------------------
  // pickle_machine.cc: the loop, containers, dict keys and the memo.
  Status Step(bool* stop);
  Status MakeTuple(std::vector<PyRef> items);
  Status MakeList(std::vector<PyRef> items, bool is_set, bool frozen);
  Status AppendTo(const PyRef& target, std::vector<PyRef> items, bool want_set);
  Status SetItems(const PyRef& target, std::vector<PyRef> items);
  StatusOr<std::size_t> KeyHash(const PyRef& key, std::uint32_t depth);
  bool KeyEqual(const PyObject& a, const PyObject& b, std::uint32_t depth);
  Status Memo(std::uint64_t index);
  Status Recall(std::uint64_t index);
  // pickle_codecs.cc: numbers, strings and bytes from opcode arguments.
  Status PushInt(std::vector<std::uint8_t> le);
  Status PushDecimal(std::string_view text, bool is_long);
  Status PushString(std::string text);
  Status PushUtf8(std::span<const std::uint8_t> bytes);
  Status PushBytes(std::span<const std::uint8_t> bytes);
  Status PushProtocol0String(std::string_view line);
  Status PushProtocol0Unicode(std::string_view line);
  // pickle_callables.cc: globals, calls, BUILD and persistent ids.
  Status PushGlobal(std::string_view module, std::string_view name);
  Status Reduce(const PyRef& callable, const PyRef& args, const PyRef* kwargs, bool newobj);
  Status Build(const PyRef& target, const PyRef& state);
  Status BuildArray(const PyRef& target, const PyTuple& state);
  Status PersistentLoad(const PyRef& pid);
  StatusOr<PyRef> RebuildTensor(const std::vector<PyRef>& args, bool v2);

  std::span<const std::uint8_t> data_;
  const PickleLimits& limits_;
  std::size_t pos_ = 0;
  std::size_t op_pos_ = 0;
  std::uint8_t op_ = 0;
  std::size_t objects_ = 0;
  std::uint64_t total_bytes_ = 0;
  std::vector<PyRef> stack_;
  std::vector<std::size_t> marks_;
  std::unordered_map<std::uint64_t, PyRef, MixHash> memo_;
  std::unordered_map<const PyObject*, ObjectInfo> info_;
  std::vector<std::pair<std::weak_ptr<PyObject>, std::size_t>> pending_arrays_;
};

}  // namespace sddpg::formats::pickle_internal

#endif  // SDDPG_FORMATS_PICKLE_INTERNAL_H_
