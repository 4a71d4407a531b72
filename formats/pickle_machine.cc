// The restricted unpickler's opcode machine. It mirrors CPython's
// Lib/pickle.py _Unpickler opcode by opcode, but every "find_class" goes
// through a fixed allow-list (pickle_callables.cc) whose entries are
// implemented in C++, so no Python code is ever involved. This file owns the
// opcode loop, the stack and MARKs, the memo, tuples, lists, sets and dicts
// (hashing keys as Python compares them), and ParsePickle.
#include "sddpg/formats/pickle.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <functional>
#include <optional>

#include "pickle_internal.h"

namespace sddpg::formats {

std::string PyObject::KindName() const {
  static constexpr std::string_view kNames[] = {
      "None",   "bool",       "int",  "float",   "str",          "bytes",
      "tuple",  "list",       "dict", "ndarray", "torch tensor", "int (beyond int64)",
      "global", "numpy dtype"};
  static_assert(std::size(kNames) == std::variant_size_v<decltype(PyObject::value)>);
  return std::string(kNames[value.index()]);
}

namespace pickle_internal {
namespace {

// Opcodes, with the names pickletools uses.
enum Op : std::uint8_t {
  kMark = '(',
  kStop = '.',
  kPop = '0',
  kPopMark = '1',
  kDup = '2',
  kFloat = 'F',
  kInt = 'I',
  kBinInt = 'J',
  kBinInt1 = 'K',
  kLong = 'L',
  kBinInt2 = 'M',
  kNone = 'N',
  kPersId = 'P',
  kBinPersId = 'Q',
  kReduce = 'R',
  kString = 'S',
  kBinString = 'T',
  kShortBinString = 'U',
  kUnicode = 'V',
  kBinUnicode = 'X',
  kAppend = 'a',
  kBuild = 'b',
  kGlobal = 'c',
  kDict = 'd',
  kEmptyDict = '}',
  kAppends = 'e',
  kGet = 'g',
  kBinGet = 'h',
  kInst = 'i',
  kLongBinGet = 'j',
  kList = 'l',
  kEmptyList = ']',
  kObj = 'o',
  kPut = 'p',
  kBinPut = 'q',
  kLongBinPut = 'r',
  kSetItem = 's',
  kTuple = 't',
  kEmptyTuple = ')',
  kSetItems = 'u',
  kBinFloat = 'G',
  kBinBytes = 'B',
  kShortBinBytes = 'C',
  kProto = 0x80,
  kNewObj = 0x81,
  kExt1 = 0x82,
  kExt2 = 0x83,
  kExt4 = 0x84,
  kTuple1 = 0x85,
  kTuple2 = 0x86,
  kTuple3 = 0x87,
  kNewTrue = 0x88,
  kNewFalse = 0x89,
  kLong1 = 0x8a,
  kLong4 = 0x8b,
  kShortBinUnicode = 0x8c,
  kBinUnicode8 = 0x8d,
  kBinBytes8 = 0x8e,
  kEmptySet = 0x8f,
  kAddItems = 0x90,
  kFrozenSet = 0x91,
  kNewObjEx = 0x92,
  kStackGlobal = 0x93,
  kMemoize = 0x94,
  kFrame = 0x95,
  kByteArray8 = 0x96,
  kNextBuffer = 0x97,
  kReadonlyBuffer = 0x98,
};

constexpr std::size_t kMaxHashChain = 64;

}  // namespace

std::string OpName(std::uint8_t op) {
  switch (op) {
    case kMark:
      return "MARK";
    case kStop:
      return "STOP";
    case kPop:
      return "POP";
    case kPopMark:
      return "POP_MARK";
    case kDup:
      return "DUP";
    case kFloat:
      return "FLOAT";
    case kInt:
      return "INT";
    case kBinInt:
      return "BININT";
    case kBinInt1:
      return "BININT1";
    case kLong:
      return "LONG";
    case kBinInt2:
      return "BININT2";
    case kNone:
      return "NONE";
    case kPersId:
      return "PERSID";
    case kBinPersId:
      return "BINPERSID";
    case kReduce:
      return "REDUCE";
    case kString:
      return "STRING";
    case kBinString:
      return "BINSTRING";
    case kShortBinString:
      return "SHORT_BINSTRING";
    case kUnicode:
      return "UNICODE";
    case kBinUnicode:
      return "BINUNICODE";
    case kAppend:
      return "APPEND";
    case kBuild:
      return "BUILD";
    case kGlobal:
      return "GLOBAL";
    case kDict:
      return "DICT";
    case kEmptyDict:
      return "EMPTY_DICT";
    case kAppends:
      return "APPENDS";
    case kGet:
      return "GET";
    case kBinGet:
      return "BINGET";
    case kInst:
      return "INST";
    case kLongBinGet:
      return "LONG_BINGET";
    case kList:
      return "LIST";
    case kEmptyList:
      return "EMPTY_LIST";
    case kObj:
      return "OBJ";
    case kPut:
      return "PUT";
    case kBinPut:
      return "BINPUT";
    case kLongBinPut:
      return "LONG_BINPUT";
    case kSetItem:
      return "SETITEM";
    case kTuple:
      return "TUPLE";
    case kEmptyTuple:
      return "EMPTY_TUPLE";
    case kSetItems:
      return "SETITEMS";
    case kBinFloat:
      return "BINFLOAT";
    case kBinBytes:
      return "BINBYTES";
    case kShortBinBytes:
      return "SHORT_BINBYTES";
    case kProto:
      return "PROTO";
    case kNewObj:
      return "NEWOBJ";
    case kExt1:
      return "EXT1";
    case kExt2:
      return "EXT2";
    case kExt4:
      return "EXT4";
    case kTuple1:
      return "TUPLE1";
    case kTuple2:
      return "TUPLE2";
    case kTuple3:
      return "TUPLE3";
    case kNewTrue:
      return "NEWTRUE";
    case kNewFalse:
      return "NEWFALSE";
    case kLong1:
      return "LONG1";
    case kLong4:
      return "LONG4";
    case kShortBinUnicode:
      return "SHORT_BINUNICODE";
    case kBinUnicode8:
      return "BINUNICODE8";
    case kBinBytes8:
      return "BINBYTES8";
    case kEmptySet:
      return "EMPTY_SET";
    case kAddItems:
      return "ADDITEMS";
    case kFrozenSet:
      return "FROZENSET";
    case kNewObjEx:
      return "NEWOBJ_EX";
    case kStackGlobal:
      return "STACK_GLOBAL";
    case kMemoize:
      return "MEMOIZE";
    case kFrame:
      return "FRAME";
    case kByteArray8:
      return "BYTEARRAY8";
    case kNextBuffer:
      return "NEXT_BUFFER";
    case kReadonlyBuffer:
      return "READONLY_BUFFER";
  }
  static constexpr char kHex[] = "0123456789abcdef";
  return std::string("opcode 0x") + kHex[op >> 4] + kHex[op & 15];
}

// ---------------------------------------------------------------------------
// Containers and the memo.

Status Unpickler::MakeTuple(std::vector<PyRef> items) {
  ASSIGN_OR_RETURN(PyRef t, New(PyTuple{}));
  ObjectInfo& info = *InfoOf(t);
  for (const PyRef& item : items) RETURN_IF_ERROR(Adopt(info, item));
  std::get<PyTuple>(t->value).items = std::move(items);
  return Push(std::move(t));
}

Status Unpickler::MakeList(std::vector<PyRef> items, bool is_set, bool frozen) {
  ASSIGN_OR_RETURN(PyRef l, New(PyList{}));
  ObjectInfo& info = *InfoOf(l);
  for (const PyRef& item : items) RETURN_IF_ERROR(Adopt(info, item));
  info.is_set = is_set;
  info.frozen = frozen;
  std::get<PyList>(l->value) = std::move(items);
  return Push(std::move(l));
}

Status Unpickler::AppendTo(const PyRef& target, std::vector<PyRef> items, bool want_set) {
  PyList* list = std::get_if<PyList>(&target->value);
  ObjectInfo* info = InfoOf(target);
  if (list == nullptr || info == nullptr || info->is_set != want_set) {
    return Corrupt(Cat(
        "expected a ", want_set ? "set" : "list", " to add to, found ",
        list == nullptr ? target->KindName() : (info != nullptr && info->is_set ? "set" : "list")));
  }
  if (info->frozen) {
    return Corrupt(Cat("the ", want_set ? "set" : "list",
                       " was already placed inside another "
                       "container or is frozen; late mutation (which is how cycles are "
                       "built) is refused"));
  }
  for (const PyRef& item : items) {
    if (item.get() == target.get()) return Corrupt("a list cannot contain itself");
    RETURN_IF_ERROR(Adopt(*info, item));
  }
  list->insert(list->end(), std::make_move_iterator(items.begin()),
               std::make_move_iterator(items.end()));
  return OkStatus();
}

StatusOr<std::size_t> Unpickler::KeyHash(const PyRef& key, std::uint32_t depth) {
  if (depth > limits_.max_nesting_depth) return Corrupt("dict key nested too deeply");
  const Value& v = key->value;
  auto mix = [](std::size_t seed, std::size_t h) {
    return seed ^ (h + 0x9e3779b97f4a7c15ULL + (seed << 6) + (seed >> 2));
  };
  if (std::holds_alternative<PyNone>(v)) return std::size_t{0x4e6f6e65};
  // bool, int and integral floats hash alike because Python treats 1 == True == 1.0.
  if (const bool* b = std::get_if<bool>(&v)) return std::hash<std::int64_t>{}(*b ? 1 : 0);
  if (const std::int64_t* i = std::get_if<std::int64_t>(&v)) return std::hash<std::int64_t>{}(*i);
  if (const double* d = std::get_if<double>(&v)) {
    if (*d >= -9.2e18 && *d <= 9.2e18 && *d == static_cast<double>(static_cast<std::int64_t>(*d))) {
      return std::hash<std::int64_t>{}(static_cast<std::int64_t>(*d));
    }
    return std::hash<double>{}(*d);
  }
  if (const std::string* s = std::get_if<std::string>(&v)) {
    return mix(1, std::hash<std::string_view>{}(*s));
  }
  if (const PyBytes* b = std::get_if<PyBytes>(&v)) {
    return mix(2, std::hash<std::string_view>{}(std::string_view(
                      reinterpret_cast<const char*>(b->data.data()), b->data.size())));
  }
  if (const PyBigInt* b = std::get_if<PyBigInt>(&v)) {
    return mix(3, std::hash<std::string_view>{}(std::string_view(
                      reinterpret_cast<const char*>(b->le_bytes.data()), b->le_bytes.size())));
  }
  if (const PyGlobal* g = std::get_if<PyGlobal>(&v)) {
    return mix(std::hash<std::string>{}(g->module), std::hash<std::string>{}(g->name));
  }
  if (const PyTuple* t = std::get_if<PyTuple>(&v)) {
    ObjectInfo* info = InfoOf(key);
    if (info != nullptr && info->hash_known) return info->hash;
    std::size_t h = 4;
    for (const PyRef& item : t->items) {
      ASSIGN_OR_RETURN(std::size_t ih, KeyHash(item, depth + 1));
      h = mix(h, ih);
    }
    if (info != nullptr) {
      info->hash_known = true;
      info->hash = h;
    }
    return h;
  }
  return Corrupt(Cat("unhashable dict key of type ", key->KindName()));
}

bool Unpickler::KeyEqual(const PyObject& a, const PyObject& b, std::uint32_t depth) {
  if (&a == &b) return true;
  if (depth > limits_.max_nesting_depth) return false;
  auto numeric = [](const Value& v) -> std::optional<double> {
    if (const bool* x = std::get_if<bool>(&v)) return *x ? 1.0 : 0.0;
    if (const double* x = std::get_if<double>(&v)) return *x;
    return std::nullopt;
  };
  const std::int64_t* ai = std::get_if<std::int64_t>(&a.value);
  const std::int64_t* bi = std::get_if<std::int64_t>(&b.value);
  if (ai && bi) return *ai == *bi;
  std::optional<double> an = numeric(a.value), bn = numeric(b.value);
  if (ai && bn)
    return static_cast<double>(*ai) == *bn && *bn == std::trunc(*bn) && std::fabs(*bn) < 9.2e18 &&
           static_cast<std::int64_t>(*bn) == *ai;
  if (bi && an) return KeyEqual(b, a, depth);
  if (an && bn) return *an == *bn;
  if (a.value.index() != b.value.index()) return false;
  if (auto* x = std::get_if<std::string>(&a.value)) return *x == std::get<std::string>(b.value);
  if (auto* x = std::get_if<PyBytes>(&a.value)) return x->data == std::get<PyBytes>(b.value).data;
  if (auto* x = std::get_if<PyBigInt>(&a.value)) return *x == std::get<PyBigInt>(b.value);
  if (std::holds_alternative<PyNone>(a.value)) return true;
  if (auto* x = std::get_if<PyGlobal>(&a.value)) {
    const PyGlobal& y = std::get<PyGlobal>(b.value);
    return x->module == y.module && x->name == y.name;
  }
  if (auto* x = std::get_if<PyTuple>(&a.value)) {
    const PyTuple& y = std::get<PyTuple>(b.value);
    if (x->items.size() != y.items.size()) return false;
    for (std::size_t i = 0; i < x->items.size(); ++i) {
      if (!KeyEqual(*x->items[i], *y.items[i], depth + 1)) return false;
    }
    return true;
  }
  return false;
}

Status Unpickler::SetItems(const PyRef& target, std::vector<PyRef> items) {
  PyDict* dict = std::get_if<PyDict>(&target->value);
  if (dict == nullptr)
    return Corrupt(Cat("expected a dict to set items in, found ", target->KindName()));
  if (items.size() % 2 != 0)
    return Corrupt(Cat("odd number of keys and values (", items.size(), ")"));
  ObjectInfo* info = InfoOf(target);
  if (info == nullptr) return InternalError("dict without bookkeeping");
  if (info->frozen) {
    return Corrupt(
        "the dict was already placed inside another container; late mutation (which "
        "is how cycles are built) is refused");
  }
  if (!info->index) {
    info->index = std::make_unique<std::unordered_multimap<std::size_t, std::size_t>>();
  }
  for (std::size_t i = 0; i < items.size(); i += 2) {
    PyRef& key = items[i];
    PyRef& value = items[i + 1];
    if (key.get() == target.get() || value.get() == target.get()) {
      return Corrupt("a dict cannot contain itself");
    }
    ASSIGN_OR_RETURN(std::size_t h, KeyHash(key, 0));
    RETURN_IF_ERROR(Adopt(*info, key));
    RETURN_IF_ERROR(Adopt(*info, value));
    bool replaced = false;
    auto [lo, hi] = info->index->equal_range(h);
    std::size_t chain = 0;
    for (auto it = lo; it != hi; ++it) {
      // Distinct keys sharing a full 64-bit hash do not happen by chance;
      // a long chain is crafted input trying to make SETITEMS quadratic.
      if (++chain > kMaxHashChain) {
        return ResourceExhaustedError(Cat(OpName(op_), " at byte ", op_pos_, ": more than ",
                                          kMaxHashChain, " dict keys share one hash"));
      }
      auto& slot = dict->items[it->second];
      if (KeyEqual(*slot.first, *key, 0)) {
        slot.second = std::move(value);  // Python keeps the first key and its position.
        replaced = true;
        break;
      }
    }
    if (!replaced) {
      info->index->emplace(h, dict->items.size());
      dict->items.emplace_back(std::move(key), std::move(value));
    }
  }
  return OkStatus();
}

Status Unpickler::Memo(std::uint64_t index) {
  ASSIGN_OR_RETURN(PyRef * top, Top());
  if (memo_.size() >= limits_.max_objects && memo_.find(index) == memo_.end()) {
    return ResourceExhaustedError(Cat(OpName(op_), " at byte ", op_pos_, ": more than ",
                                      limits_.max_objects, " memo entries"));
  }
  memo_[index] = *top;
  return OkStatus();
}

Status Unpickler::Recall(std::uint64_t index) {
  auto it = memo_.find(index);
  if (it == memo_.end()) return Corrupt(Cat("memo has no entry ", index));
  return Push(it->second);
}

// ---------------------------------------------------------------------------
// The opcode loop.

Status Unpickler::Step(bool* stop) {
  switch (op_) {
    case kProto: {
      ASSIGN_OR_RETURN(std::uint64_t v, ReadUInt(1));
      if (v > 4) {
        return UnimplementedError(Cat("pickle protocol ", v, " (PROTO at byte ", op_pos_,
                                      ") is not supported; protocols 0 to 4 are"));
      }
      return OkStatus();
    }
    case kFrame: {
      ASSIGN_OR_RETURN(std::uint64_t n, ReadUInt(8));
      if (n > data_.size() - pos_) return Truncated(n);
      return OkStatus();
    }
    case kStop: {
      if (!marks_.empty() || stack_.size() != 1) {
        return Corrupt(Cat("expected exactly one value and no MARK on the stack, found ",
                           stack_.size(), " values and ", marks_.size(), " MARKs"));
      }
      *stop = true;
      return OkStatus();
    }
    case kMark:
      if (marks_.size() >= limits_.max_objects) {
        return ResourceExhaustedError(
            Cat("MARK at byte ", op_pos_, ": more than ", limits_.max_objects, " open MARKs"));
      }
      marks_.push_back(stack_.size());
      return OkStatus();
    case kPop:
      // CPython pops the mark when the stack above it is empty.
      if (Available() == 0 && !marks_.empty()) {
        return PopMark().status();
      }
      return Pop().status();
    case kPopMark:
      return PopMark().status();
    case kDup: {
      ASSIGN_OR_RETURN(PyRef * top, Top());
      return Push(*top);
    }

    // --- numbers ---
    case kNone:
      return PushNew(PyNone{});
    case kNewTrue:
      return PushNew(true);
    case kNewFalse:
      return PushNew(false);
    case kBinInt: {
      ASSIGN_OR_RETURN(std::uint64_t v, ReadUInt(4));
      return PushNew(std::int64_t{static_cast<std::int32_t>(static_cast<std::uint32_t>(v))});
    }
    case kBinInt1: {
      ASSIGN_OR_RETURN(std::uint64_t v, ReadUInt(1));
      return PushNew(static_cast<std::int64_t>(v));
    }
    case kBinInt2: {
      ASSIGN_OR_RETURN(std::uint64_t v, ReadUInt(2));
      return PushNew(static_cast<std::int64_t>(v));
    }
    case kInt:
    case kLong: {
      ASSIGN_OR_RETURN(std::string_view line, ReadLine());
      return PushDecimal(line, op_ == kLong);
    }
    case kLong1:
    case kLong4: {
      ASSIGN_OR_RETURN(std::uint64_t n, ReadLength(op_ == kLong1 ? 1 : 4, op_ == kLong4));
      ASSIGN_OR_RETURN(auto b, Take(n));
      return PushInt(std::vector<std::uint8_t>(b.begin(), b.end()));
    }
    case kFloat: {
      ASSIGN_OR_RETURN(std::string_view line, ReadLine());
      line = Trim(line);
      double v = 0;
      auto [end, ec] = std::from_chars(line.data(), line.data() + line.size(), v);
      if (ec != std::errc() || end != line.data() + line.size() || line.empty()) {
        return Corrupt(Cat("expected a float, found '", Printable(line), "'"));
      }
      return PushNew(v);
    }
    case kBinFloat: {
      ASSIGN_OR_RETURN(auto b, Take(8));
      std::uint64_t u = 0;
      for (int i = 0; i < 8; ++i) u = (u << 8) | b[i];  // big-endian
      return PushNew(std::bit_cast<double>(u));
    }

    // --- strings and bytes ---
    case kString: {
      ASSIGN_OR_RETURN(std::string_view line, ReadLine());
      return PushProtocol0String(line);
    }
    case kBinString:
    case kShortBinString: {
      ASSIGN_OR_RETURN(std::uint64_t n, ReadLength(op_ == kBinString ? 4 : 1, op_ == kBinString));
      ASSIGN_OR_RETURN(auto b, Take(n));
      return PushString(
          Latin1ToUtf8(std::string_view(reinterpret_cast<const char*>(b.data()), b.size())));
    }
    case kUnicode: {
      ASSIGN_OR_RETURN(std::string_view line, ReadLine());
      return PushProtocol0Unicode(line);
    }
    case kBinUnicode:
    case kShortBinUnicode:
    case kBinUnicode8: {
      const int width = op_ == kBinUnicode ? 4 : op_ == kShortBinUnicode ? 1 : 8;
      ASSIGN_OR_RETURN(std::uint64_t n, ReadLength(width, false));
      ASSIGN_OR_RETURN(auto b, Take(n));
      return PushUtf8(b);
    }
    case kBinBytes:
    case kShortBinBytes:
    case kBinBytes8: {
      const int width = op_ == kBinBytes ? 4 : op_ == kShortBinBytes ? 1 : 8;
      ASSIGN_OR_RETURN(std::uint64_t n, ReadLength(width, false));
      ASSIGN_OR_RETURN(auto b, Take(n));
      return PushBytes(b);
    }
    case kByteArray8:
    case kNextBuffer:
    case kReadonlyBuffer:
      return UnimplementedError(Cat(OpName(op_), " at byte ", op_pos_,
                                    " is a protocol 5 opcode; protocols 0 to 4 are supported"));

    // --- containers ---
    case kEmptyTuple:
      return MakeTuple({});
    case kTuple: {
      ASSIGN_OR_RETURN(auto items, PopMark());
      return MakeTuple(std::move(items));
    }
    case kTuple1:
    case kTuple2:
    case kTuple3: {
      const std::size_t n = op_ - kTuple1 + 1;
      if (Available() < n) return Underflow(n);
      std::vector<PyRef> items(std::make_move_iterator(stack_.end() - n),
                               std::make_move_iterator(stack_.end()));
      stack_.resize(stack_.size() - n);
      return MakeTuple(std::move(items));
    }
    case kEmptyList:
      return MakeList({}, false, false);
    case kList: {
      ASSIGN_OR_RETURN(auto items, PopMark());
      return MakeList(std::move(items), false, false);
    }
    case kEmptySet:
      return MakeList({}, true, false);
    case kFrozenSet: {
      ASSIGN_OR_RETURN(auto items, PopMark());
      return MakeList(std::move(items), true, true);
    }
    case kAppend: {
      ASSIGN_OR_RETURN(PyRef item, Pop());
      ASSIGN_OR_RETURN(PyRef * target, Top());
      std::vector<PyRef> items;
      items.push_back(std::move(item));
      return AppendTo(*target, std::move(items), false);
    }
    case kAppends:
    case kAddItems: {
      ASSIGN_OR_RETURN(auto items, PopMark());
      ASSIGN_OR_RETURN(PyRef * target, Top());
      return AppendTo(*target, std::move(items), op_ == kAddItems);
    }
    case kEmptyDict: {
      ASSIGN_OR_RETURN(PyRef d, New(PyDict{}));
      return Push(std::move(d));
    }
    case kDict: {
      ASSIGN_OR_RETURN(auto items, PopMark());
      ASSIGN_OR_RETURN(PyRef d, New(PyDict{}));
      RETURN_IF_ERROR(SetItems(d, std::move(items)));
      return Push(std::move(d));
    }
    case kSetItem: {
      if (Available() < 3) return Underflow(3);
      std::vector<PyRef> items(std::make_move_iterator(stack_.end() - 2),
                               std::make_move_iterator(stack_.end()));
      stack_.resize(stack_.size() - 2);
      return SetItems(stack_.back(), std::move(items));
    }
    case kSetItems: {
      ASSIGN_OR_RETURN(auto items, PopMark());
      ASSIGN_OR_RETURN(PyRef * target, Top());
      return SetItems(*target, std::move(items));
    }

    // --- memo ---
    case kPut: {
      ASSIGN_OR_RETURN(std::string_view line, ReadLine());
      line = Trim(line);
      std::uint64_t idx = 0;
      auto [end, ec] = std::from_chars(line.data(), line.data() + line.size(), idx);
      if (ec != std::errc() || end != line.data() + line.size()) {
        return Corrupt(Cat("expected a memo index, found '", Printable(line), "'"));
      }
      return Memo(idx);
    }
    case kBinPut:
    case kLongBinPut: {
      ASSIGN_OR_RETURN(std::uint64_t idx, ReadUInt(op_ == kBinPut ? 1 : 4));
      return Memo(idx);
    }
    case kMemoize:
      return Memo(memo_.size());
    case kGet: {
      ASSIGN_OR_RETURN(std::string_view line, ReadLine());
      line = Trim(line);
      std::uint64_t idx = 0;
      auto [end, ec] = std::from_chars(line.data(), line.data() + line.size(), idx);
      if (ec != std::errc() || end != line.data() + line.size()) {
        return Corrupt(Cat("expected a memo index, found '", Printable(line), "'"));
      }
      return Recall(idx);
    }
    case kBinGet:
    case kLongBinGet: {
      ASSIGN_OR_RETURN(std::uint64_t idx, ReadUInt(op_ == kBinGet ? 1 : 4));
      return Recall(idx);
    }

    // --- globals and calls ---
    case kGlobal: {
      ASSIGN_OR_RETURN(std::string_view module, ReadLine());
      ASSIGN_OR_RETURN(std::string_view name, ReadLine());
      return PushGlobal(module, name);
    }
    case kStackGlobal: {
      ASSIGN_OR_RETURN(PyRef name, Pop());
      ASSIGN_OR_RETURN(PyRef module, Pop());
      if (module->AsString() == nullptr || name->AsString() == nullptr) {
        return Corrupt(Cat("module and name must be str, found ", module->KindName(), " and ",
                           name->KindName()));
      }
      return PushGlobal(*module->AsString(), *name->AsString());
    }
    case kInst: {
      ASSIGN_OR_RETURN(std::string_view module, ReadLine());
      ASSIGN_OR_RETURN(std::string_view name, ReadLine());
      return Refuse(module, name, " through INST");
    }
    case kObj: {
      ASSIGN_OR_RETURN(auto items, PopMark());
      if (!items.empty()) {
        if (const PyGlobal* g = items[0]->AsGlobal())
          return Refuse(g->module, g->name, " through OBJ");
      }
      return PermissionDeniedError(
          Cat("refusing to load: pickle instantiates an object with OBJ "
              "at byte ",
              op_pos_));
    }
    case kExt1:
    case kExt2:
    case kExt4: {
      ASSIGN_OR_RETURN(std::uint64_t code, ReadUInt(op_ == kExt1 ? 1 : op_ == kExt2 ? 2 : 4));
      return PermissionDeniedError(
          Cat("refusing to load: pickle calls the copyreg extension "
              "registry (",
              OpName(op_), " code ", code, " at byte ", op_pos_, ")"));
    }
    case kReduce: {
      if (Available() < 2) return Underflow(2);
      ASSIGN_OR_RETURN(PyRef args, Pop());
      ASSIGN_OR_RETURN(PyRef callable, Pop());
      return Reduce(callable, args, nullptr, false);
    }
    case kNewObj: {
      if (Available() < 2) return Underflow(2);
      ASSIGN_OR_RETURN(PyRef args, Pop());
      ASSIGN_OR_RETURN(PyRef cls, Pop());
      return Reduce(cls, args, nullptr, true);
    }
    case kNewObjEx: {
      if (Available() < 3) return Underflow(3);
      ASSIGN_OR_RETURN(PyRef kwargs, Pop());
      ASSIGN_OR_RETURN(PyRef args, Pop());
      ASSIGN_OR_RETURN(PyRef cls, Pop());
      return Reduce(cls, args, &kwargs, true);
    }
    case kBuild: {
      if (Available() < 2) return Underflow(2);
      ASSIGN_OR_RETURN(PyRef state, Pop());
      return Build(stack_.back(), state);
    }
    case kPersId: {
      ASSIGN_OR_RETURN(std::string_view line, ReadLine());
      ASSIGN_OR_RETURN(PyRef pid, New(std::string(line)));
      return PersistentLoad(pid);
    }
    case kBinPersId: {
      ASSIGN_OR_RETURN(PyRef pid, Pop());
      return PersistentLoad(pid);
    }
  }
  return Corrupt("unknown opcode");
}

StatusOr<PickleResult> Unpickler::Run() {
  bool stop = false;
  while (!stop) {
    if (pos_ >= data_.size()) {
      return OutOfRangeError(Cat("truncated at byte ", data_.size(),
                                 " while reading the next opcode (the pickle ended without "
                                 "STOP)"));
    }
    op_pos_ = pos_;
    op_ = data_[pos_++];
    RETURN_IF_ERROR(Step(&stop));
  }
  PickleResult result;
  result.value = std::move(stack_.back());
  result.bytes_consumed = pos_;
  stack_.clear();
  memo_.clear();
  for (const auto& [weak, at] : pending_arrays_) {
    PyRef alive = weak.lock();
    if (alive == nullptr) continue;
    const ObjectInfo* info = InfoOf(alive);
    if (info != nullptr && info->pending_array) {
      return DataLossError(
          Cat("ndarray created by REDUCE at byte ", at, " was never filled by BUILD"));
    }
  }
  return result;
}

}  // namespace pickle_internal

StatusOr<PickleResult> ParsePickle(std::span<const std::uint8_t> data, const PickleLimits& limits) {
  pickle_internal::Unpickler u(data, limits);
  return u.Run();
}

}  // namespace sddpg::formats
