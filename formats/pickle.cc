// The restricted unpickler. It mirrors CPython's Lib/pickle.py _Unpickler
// opcode by opcode, but every "find_class" goes through a fixed allow-list
// whose entries are implemented here, so no Python code is ever involved.
#include "sddpg/formats/pickle.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <sstream>
#include <string_view>
#include <unordered_map>

namespace sddpg::formats {

std::string PyObject::KindName() const {
  static constexpr std::string_view kNames[] = {
      "None",   "bool",       "int",  "float",   "str",          "bytes",
      "tuple",  "list",       "dict", "ndarray", "torch tensor", "int (beyond int64)",
      "global", "numpy dtype"};
  static_assert(std::size(kNames) == std::variant_size_v<decltype(PyObject::value)>);
  return std::string(kNames[value.index()]);
}

namespace {

using Value = decltype(PyObject::value);

template <typename... Args>
std::string Cat(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}

// Names and strings from the input, made safe and short for an error message.
std::string Printable(std::string_view s, std::size_t max_len = 80) {
  std::string out;
  for (std::size_t i = 0; i < s.size() && i < max_len; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      static constexpr char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (s.size() > max_len) out += "...";
  return out;
}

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
// Text helpers. std::string values hold UTF-8.

void AppendUtf8(std::uint32_t cp, std::string* out) {
  if (cp < 0x80) {
    out->push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    out->push_back(static_cast<char>(0xc0 | (cp >> 6)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  } else if (cp < 0x10000) {
    out->push_back(static_cast<char>(0xe0 | (cp >> 12)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  } else {
    out->push_back(static_cast<char>(0xf0 | (cp >> 18)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  }
}

// Decodes UTF-8 as Python's pickle does ("surrogatepass": lone surrogates
// are accepted). Calls `sink(code_point)`; returns the offset of the first
// invalid byte, or npos when the text is valid.
template <typename Sink>
std::size_t DecodeUtf8(std::string_view s, Sink&& sink) {
  std::size_t i = 0;
  while (i < s.size()) {
    const std::uint8_t c = static_cast<std::uint8_t>(s[i]);
    std::uint32_t cp;
    int extra;
    std::uint32_t min;
    if (c < 0x80) {
      sink(c);
      ++i;
      continue;
    } else if ((c & 0xe0) == 0xc0) {
      cp = c & 0x1f, extra = 1, min = 0x80;
    } else if ((c & 0xf0) == 0xe0) {
      cp = c & 0x0f, extra = 2, min = 0x800;
    } else if ((c & 0xf8) == 0xf0) {
      cp = c & 0x07, extra = 3, min = 0x10000;
    } else {
      return i;
    }
    if (s.size() - i <= static_cast<std::size_t>(extra)) return i;
    for (int k = 1; k <= extra; ++k) {
      const std::uint8_t d = static_cast<std::uint8_t>(s[i + k]);
      if ((d & 0xc0) != 0x80) return i;
      cp = (cp << 6) | (d & 0x3f);
    }
    if (cp < min || cp > 0x10ffff) return i;
    sink(cp);
    i += extra + 1;
  }
  return std::string_view::npos;
}

std::string Latin1ToUtf8(std::string_view bytes) {
  std::string out;
  out.reserve(bytes.size());
  for (char c : bytes) AppendUtf8(static_cast<std::uint8_t>(c), &out);
  return out;
}

// str.encode('latin1'): false if a character is above U+00FF.
bool Utf8ToLatin1(std::string_view text, std::vector<std::uint8_t>* out) {
  bool ok = true;
  out->clear();
  out->reserve(text.size());
  const std::size_t bad = DecodeUtf8(text, [&](std::uint32_t cp) {
    if (cp > 0xff) ok = false;
    out->push_back(static_cast<std::uint8_t>(cp));
  });
  return ok && bad == std::string_view::npos;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) {
    s.remove_prefix(1);
  }
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// ---------------------------------------------------------------------------
// Integers beyond int64.

// Strips redundant sign-extension bytes; returns the int64 value when it fits.
std::optional<std::int64_t> NormalizeTwosComplement(std::vector<std::uint8_t>* le) {
  if (le->empty()) return 0;
  while (le->size() > 1) {
    const std::uint8_t last = le->back();
    const std::uint8_t prev = (*le)[le->size() - 2];
    if ((last == 0x00 && (prev & 0x80) == 0) || (last == 0xff && (prev & 0x80) != 0)) {
      le->pop_back();
    } else {
      break;
    }
  }
  if (le->size() > 8) return std::nullopt;
  std::uint64_t u = (le->back() & 0x80) ? ~std::uint64_t{0} : 0;
  for (std::size_t i = 0; i < le->size(); ++i) {
    u &= ~(std::uint64_t{0xff} << (8 * i));
    u |= std::uint64_t{(*le)[i]} << (8 * i);
  }
  return static_cast<std::int64_t>(u);
}

// Python refuses int() of more digits than this (sys.get_int_max_str_digits),
// which also keeps the quadratic decimal conversion below cheap.
constexpr std::size_t kMaxDecimalDigits = 4300;

// ---------------------------------------------------------------------------
// The allow-list.

enum class Callable {
  kReconstruct,
  kNdArray,
  kDType,
  kCodecsEncode,
  kOrderedDict,
  kRebuildTensor,
  kRebuildTensorV2,
  kRebuildParameter,
  kFloatStorage,
  kDoubleStorage,
  kIntStorage,
  kLongStorage,
};

struct AllowedGlobal {
  std::string_view module;
  std::string_view name;
  Callable id;
};

constexpr AllowedGlobal kAllowList[] = {
    {"numpy.core.multiarray", "_reconstruct", Callable::kReconstruct},
    {"numpy._core.multiarray", "_reconstruct", Callable::kReconstruct},
    {"numpy", "ndarray", Callable::kNdArray},
    {"numpy", "dtype", Callable::kDType},
    {"_codecs", "encode", Callable::kCodecsEncode},
    {"collections", "OrderedDict", Callable::kOrderedDict},
    {"torch._utils", "_rebuild_tensor", Callable::kRebuildTensor},
    {"torch._utils", "_rebuild_tensor_v2", Callable::kRebuildTensorV2},
    {"torch._utils", "_rebuild_parameter", Callable::kRebuildParameter},
    {"torch", "FloatStorage", Callable::kFloatStorage},
    {"torch", "DoubleStorage", Callable::kDoubleStorage},
    {"torch", "IntStorage", Callable::kIntStorage},
    {"torch", "LongStorage", Callable::kLongStorage},
};

std::optional<Callable> LookUpGlobal(std::string_view module, std::string_view name) {
  for (const AllowedGlobal& g : kAllowList) {
    if (g.module == module && g.name == name) return g.id;
  }
  return std::nullopt;
}

std::optional<DType> StorageDType(Callable id) {
  switch (id) {
    case Callable::kFloatStorage:
      return DType::kFloat32;
    case Callable::kDoubleStorage:
      return DType::kFloat64;
    case Callable::kIntStorage:
      return DType::kInt32;
    case Callable::kLongStorage:
      return DType::kInt64;
    default:
      return std::nullopt;
  }
}

// numpy typestrings: 'f4', '<f8', '>i4', and the long names.
std::optional<NumpyDType> ParseDTypeName(std::string_view s) {
  NumpyDType t;
  if (!s.empty() && (s[0] == '<' || s[0] == '>' || s[0] == '|' || s[0] == '=')) {
    t.big_endian = s[0] == '>' || (s[0] == '=' && std::endian::native == std::endian::big);
    s.remove_prefix(1);
  }
  if (s == "f4" || s == "float32") {
    t.dtype = DType::kFloat32;
  } else if (s == "f8" || s == "float64") {
    t.dtype = DType::kFloat64;
  } else if (s == "i4" || s == "int32") {
    t.dtype = DType::kInt32;
  } else if (s == "i8" || s == "int64") {
    t.dtype = DType::kInt64;
  } else {
    return std::nullopt;
  }
  return t;
}

constexpr std::size_t kMaxHashChain = 64;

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

bool NeedsInfo(const Value& v) {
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
  Status Step(bool* stop);
  Status PushInt(std::vector<std::uint8_t> le);
  Status PushDecimal(std::string_view text, bool is_long);
  Status PushString(std::string text);
  Status PushUtf8(std::span<const std::uint8_t> bytes);
  Status PushBytes(std::span<const std::uint8_t> bytes);
  Status PushProtocol0String(std::string_view line);
  Status PushProtocol0Unicode(std::string_view line);
  Status PushGlobal(std::string_view module, std::string_view name);
  Status MakeTuple(std::vector<PyRef> items);
  Status MakeList(std::vector<PyRef> items, bool is_set, bool frozen);
  Status AppendTo(const PyRef& target, std::vector<PyRef> items, bool want_set);
  Status SetItems(const PyRef& target, std::vector<PyRef> items);
  Status Memo(std::uint64_t index);
  Status Recall(std::uint64_t index);
  Status Reduce(const PyRef& callable, const PyRef& args, const PyRef* kwargs, bool newobj);
  Status Build(const PyRef& target, const PyRef& state);
  Status BuildArray(const PyRef& target, const PyTuple& state);
  Status PersistentLoad(const PyRef& pid);
  StatusOr<PyRef> RebuildTensor(const std::vector<PyRef>& args, bool v2);
  StatusOr<std::size_t> KeyHash(const PyRef& key, std::uint32_t depth);
  bool KeyEqual(const PyObject& a, const PyObject& b, std::uint32_t depth);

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

// ---------------------------------------------------------------------------

Status Unpickler::PushInt(std::vector<std::uint8_t> le) {
  if (std::optional<std::int64_t> v = NormalizeTwosComplement(&le)) {
    return PushNew(*v);
  }
  RETURN_IF_ERROR(Charge(le.size()));
  return PushNew(PyBigInt{std::move(le)});
}

Status Unpickler::PushDecimal(std::string_view text, bool is_long) {
  text = Trim(text);
  if (is_long && !text.empty() && text.back() == 'L') text.remove_suffix(1);
  if (!is_long && (text == "01" || text == "00")) return PushNew(text == "01");
  bool negative = false;
  std::string_view digits = text;
  if (!digits.empty() && (digits[0] == '-' || digits[0] == '+')) {
    negative = digits[0] == '-';
    digits.remove_prefix(1);
  }
  if (digits.empty() ||
      !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return Corrupt(Cat("expected a decimal integer, found '", Printable(text), "'"));
  }
  if (digits.size() > kMaxDecimalDigits) {
    return ResourceExhaustedError(Cat(OpName(op_), " at byte ", op_pos_, ": integer with ",
                                      digits.size(), " digits (at most ", kMaxDecimalDigits,
                                      " are accepted)"));
  }
  // Magnitude in little-endian base 256, then two's complement.
  std::vector<std::uint8_t> mag;
  for (char c : digits) {
    unsigned carry = static_cast<unsigned>(c - '0');
    for (std::uint8_t& b : mag) {
      const unsigned v = b * 10u + carry;
      b = static_cast<std::uint8_t>(v & 0xff);
      carry = v >> 8;
    }
    while (carry != 0) {
      mag.push_back(static_cast<std::uint8_t>(carry & 0xff));
      carry >>= 8;
    }
  }
  mag.push_back(0);  // room for the sign bit
  if (negative) {
    unsigned carry = 1;
    for (std::uint8_t& b : mag) {
      const unsigned v = static_cast<std::uint8_t>(~b) + carry;
      b = static_cast<std::uint8_t>(v & 0xff);
      carry = v >> 8;
    }
  }
  return PushInt(std::move(mag));
}

Status Unpickler::PushString(std::string text) {
  RETURN_IF_ERROR(Charge(text.size()));
  return PushNew(std::move(text));
}

Status Unpickler::PushUtf8(std::span<const std::uint8_t> bytes) {
  std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  const std::size_t bad = DecodeUtf8(text, [](std::uint32_t) {});
  if (bad != std::string_view::npos) {
    return Corrupt(Cat("invalid UTF-8 at offset ", bad, " of a ", bytes.size(), "-byte string"));
  }
  return PushString(std::string(text));
}

Status Unpickler::PushBytes(std::span<const std::uint8_t> bytes) {
  RETURN_IF_ERROR(Charge(bytes.size()));
  return PushNew(PyBytes{std::vector<std::uint8_t>(bytes.begin(), bytes.end())});
}

// STRING: a Python 2 repr, decoded like codecs.escape_decode, then latin-1.
Status Unpickler::PushProtocol0String(std::string_view line) {
  if (line.size() < 2 || line.front() != line.back() ||
      (line.front() != '\'' && line.front() != '"')) {
    return Corrupt("the STRING argument must be quoted");
  }
  line = line.substr(1, line.size() - 2);
  std::string raw;
  for (std::size_t i = 0; i < line.size(); ++i) {
    if (line[i] != '\\') {
      raw += line[i];
      continue;
    }
    if (++i == line.size()) return Corrupt("STRING ends with a lone backslash");
    const char c = line[i];
    switch (c) {
      case '\n':
        break;
      case '\\':
        raw += '\\';
        break;
      case '\'':
        raw += '\'';
        break;
      case '"':
        raw += '"';
        break;
      case 'a':
        raw += '\a';
        break;
      case 'b':
        raw += '\b';
        break;
      case 'f':
        raw += '\f';
        break;
      case 'n':
        raw += '\n';
        break;
      case 'r':
        raw += '\r';
        break;
      case 't':
        raw += '\t';
        break;
      case 'v':
        raw += '\v';
        break;
      case 'x': {
        if (i + 2 >= line.size() || HexValue(line[i + 1]) < 0 || HexValue(line[i + 2]) < 0) {
          return Corrupt("invalid \\x escape in STRING");
        }
        raw += static_cast<char>(HexValue(line[i + 1]) * 16 + HexValue(line[i + 2]));
        i += 2;
        break;
      }
      default:
        if (c >= '0' && c <= '7') {
          int v = c - '0';
          for (int k = 0; k < 2 && i + 1 < line.size() && line[i + 1] >= '0' && line[i + 1] <= '7';
               ++k) {
            v = v * 8 + (line[++i] - '0');
          }
          raw += static_cast<char>(v & 0xff);
        } else {
          raw += '\\';
          raw += c;
        }
    }
  }
  return PushString(Latin1ToUtf8(raw));
}

// UNICODE: raw-unicode-escape, i.e. latin-1 with \uXXXX and \UXXXXXXXX.
Status Unpickler::PushProtocol0Unicode(std::string_view line) {
  std::string out;
  std::size_t i = 0;
  while (i < line.size()) {
    if (line[i] != '\\') {
      AppendUtf8(static_cast<std::uint8_t>(line[i]), &out);
      ++i;
      continue;
    }
    std::size_t run = 0;
    while (i + run < line.size() && line[i + run] == '\\') ++run;
    const std::size_t after = i + run;
    const bool escape =
        run % 2 == 1 && after < line.size() && (line[after] == 'u' || line[after] == 'U');
    out.append(escape ? run - 1 : run, '\\');
    i = after;
    if (!escape) continue;
    const std::size_t ndigits = line[after] == 'u' ? 4 : 8;
    if (line.size() - after - 1 < ndigits) return Corrupt("truncated \\u escape in UNICODE");
    std::uint32_t cp = 0;
    for (std::size_t k = 0; k < ndigits; ++k) {
      const int h = HexValue(line[after + 1 + k]);
      if (h < 0) return Corrupt("invalid \\u escape in UNICODE");
      cp = cp * 16 + static_cast<std::uint32_t>(h);
    }
    if (cp > 0x10ffff) return Corrupt("\\U escape beyond U+10FFFF in UNICODE");
    AppendUtf8(cp, &out);
    i = after + 1 + ndigits;
  }
  return PushString(std::move(out));
}

Status Unpickler::PushGlobal(std::string_view module, std::string_view name) {
  if (!LookUpGlobal(module, name).has_value()) return Refuse(module, name);
  return PushNew(PyGlobal{std::string(module), std::string(name)});
}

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

Status Unpickler::PersistentLoad(const PyRef& pid) {
  const PyTuple* t = pid->AsTuple();
  const std::string* tag = nullptr;
  if (t == nullptr || t->items.empty() || (tag = t->items[0]->AsString()) == nullptr ||
      *tag != "storage") {
    return Corrupt(Cat("persistent id is a ", pid->KindName(),
                       "; only torch storage ids ('storage', type, key, location, numel) are "
                       "supported"));
  }
  if (t->items.size() != 5 && t->items.size() != 6) {
    return Corrupt(Cat("torch storage id has ", t->items.size(), " fields, expected 5 or 6"));
  }
  const PyGlobal* type = t->items[1]->AsGlobal();
  std::optional<Callable> id;
  if (type != nullptr) id = LookUpGlobal(type->module, type->name);
  std::optional<DType> dtype;
  if (id) dtype = StorageDType(*id);
  if (!dtype) {
    return Corrupt(Cat("torch storage id field 1 is a ", t->items[1]->KindName(),
                       ", expected a storage class such as torch.FloatStorage"));
  }
  const std::string* key = t->items[2]->AsString();
  const std::string* location = t->items[3]->AsString();
  const std::int64_t* numel = t->items[4]->AsInt();
  if (key == nullptr) return Corrupt("torch storage id key (field 2) is not a str");
  if (location == nullptr) return Corrupt("torch storage id location (field 3) is not a str");
  if (numel == nullptr || *numel < 0) {
    return Corrupt("torch storage id numel (field 4) is not a non-negative int");
  }
  if (t->items.size() == 6 && !t->items[5]->IsNone()) {
    return UnimplementedError(Cat(OpName(op_), " at byte ", op_pos_, ": torch storage '",
                                  Printable(*key),
                                  "' is a view of another storage, which is "
                                  "not supported"));
  }
  TorchTensorRef ref;
  ref.dtype = *dtype;
  ref.storage_key = *key;
  ref.storage_numel = *numel;
  ref.shape = {*numel};
  ref.stride = {1};
  ASSIGN_OR_RETURN(PyRef obj, New(std::move(ref)));
  InfoOf(obj)->storage = true;
  return Push(std::move(obj));
}

StatusOr<std::vector<std::int64_t>> IntTuple(const PyRef& p) {
  const PyTuple* t = p->AsTuple();
  if (t == nullptr) return InvalidArgumentError(Cat("a ", p->KindName(), " instead of a tuple"));
  std::vector<std::int64_t> out;
  out.reserve(t->items.size());
  for (const PyRef& item : t->items) {
    const std::int64_t* v = item->AsInt();
    if (v == nullptr) {
      return InvalidArgumentError(Cat("a tuple holding a ", item->KindName(), " instead of ints"));
    }
    if (*v < 0) return InvalidArgumentError(Cat("a tuple holding the negative value ", *v));
    out.push_back(*v);
  }
  return out;
}

std::string DimsString(const std::vector<std::int64_t>& dims) {
  NdArray a;
  a.shape = dims;
  return a.ShapeString();
}

StatusOr<PyRef> Unpickler::RebuildTensor(const std::vector<PyRef>& args, bool v2) {
  const char* fn = v2 ? "torch._utils._rebuild_tensor_v2" : "torch._utils._rebuild_tensor";
  if (v2 ? (args.size() != 6 && args.size() != 7) : args.size() != 4) {
    return Corrupt(Cat(fn, " takes ", v2 ? "6 or 7" : "4", " arguments, got ", args.size()));
  }
  const TorchTensorRef* storage = args[0]->AsTorchTensor();
  ObjectInfo* sinfo = InfoOf(args[0]);
  if (storage == nullptr || sinfo == nullptr || !sinfo->storage) {
    return Corrupt(Cat(fn, " argument 0 is a ", args[0]->KindName(),
                       ", expected a storage from a persistent id"));
  }
  const std::int64_t* offset = args[1]->AsInt();
  if (offset == nullptr || *offset < 0) {
    return Corrupt(Cat(fn, " storage_offset is not a non-negative int"));
  }
  auto size = IntTuple(args[2]);
  if (!size.ok()) return Corrupt(Cat(fn, " size is ", size.status().message()));
  auto stride = IntTuple(args[3]);
  if (!stride.ok()) return Corrupt(Cat(fn, " stride is ", stride.status().message()));
  if (size->size() != stride->size()) {
    return Corrupt(Cat(fn, " size ", DimsString(*size), " and stride ", DimsString(*stride),
                       " differ in length"));
  }
  if (v2) {
    if (!std::holds_alternative<bool>(args[4]->value)) {
      return Corrupt(Cat(fn, " requires_grad is a ", args[4]->KindName(), ", expected bool"));
    }
    if (args[5]->AsDict() == nullptr) {
      return Corrupt(
          Cat(fn, " backward_hooks is a ", args[5]->KindName(), ", expected an OrderedDict"));
    }
    if (args.size() == 7 && !args[6]->IsNone() && args[6]->AsDict() == nullptr) {
      return Corrupt(Cat(fn, " metadata is a ", args[6]->KindName(), ", expected None or dict"));
    }
  }
  std::int64_t numel = 1;
  for (std::int64_t d : *size) {
    if (__builtin_mul_overflow(numel, d, &numel)) {
      return Corrupt(Cat(fn, " size ", DimsString(*size), " overflows int64"));
    }
  }
  // The highest element a non-empty view touches must lie inside the
  // storage; arithmetic overflow means it certainly does not.
  bool inside = true;
  if (numel > 0) {
    std::int64_t last = *offset;
    for (std::size_t i = 0; i < size->size() && inside; ++i) {
      std::int64_t step;
      inside = !__builtin_mul_overflow((*size)[i] - 1, (*stride)[i], &step) &&
               !__builtin_add_overflow(last, step, &last);
    }
    inside = inside && last < storage->storage_numel;
  }
  if (!inside) {
    return Corrupt(Cat(fn, ": tensor of size ", DimsString(*size), " and stride ",
                       DimsString(*stride), " at offset ", *offset,
                       " reaches past the end of storage '", Printable(storage->storage_key),
                       "' of ", storage->storage_numel, " elements"));
  }
  TorchTensorRef t = *storage;
  t.storage_offset = *offset;
  t.shape = std::move(*size);
  t.stride = std::move(*stride);
  return New(std::move(t));
}

Status Unpickler::Reduce(const PyRef& callable, const PyRef& args_obj, const PyRef* kwargs,
                         bool newobj) {
  const PyGlobal* g = callable->AsGlobal();
  if (g == nullptr) {
    return Corrupt(Cat("the callable is a ", callable->KindName(), ", not a class or function"));
  }
  const std::string qual = g->module + "." + g->name;
  const PyTuple* args_tuple = args_obj->AsTuple();
  if (args_tuple == nullptr) {
    return Corrupt(
        Cat("the arguments of ", qual, " are a ", args_obj->KindName(), ", not a tuple"));
  }
  const std::vector<PyRef>& args = args_tuple->items;
  if (kwargs != nullptr) {
    const PyDict* kw = (*kwargs)->AsDict();
    if (kw == nullptr || !kw->items.empty()) {
      return Corrupt(Cat("keyword arguments to ", qual, " are not supported"));
    }
  }
  const Callable id = *LookUpGlobal(g->module, g->name);
  if (newobj && id != Callable::kOrderedDict && id != Callable::kDType) {
    if (id == Callable::kNdArray) {
      return UnimplementedError(Cat(OpName(op_), " at byte ", op_pos_,
                                    ": numpy.ndarray.__new__ is not supported; numpy pickles use "
                                    "numpy.core.multiarray._reconstruct"));
    }
    return Corrupt(Cat(qual, " is not a class that ", OpName(op_), " can instantiate"));
  }
  switch (id) {
    case Callable::kOrderedDict: {
      if (!args.empty()) {
        return UnimplementedError(Cat(OpName(op_), " at byte ", op_pos_,
                                      ": collections.OrderedDict with arguments is not supported "
                                      "(pickles build it empty, then SETITEMS)"));
      }
      return PushNew(PyDict{});
    }
    case Callable::kDType: {
      if (args.empty() || args.size() > 3) {
        return Corrupt(Cat("numpy.dtype takes 1 to 3 arguments, got ", args.size()));
      }
      const std::string* name = args[0]->AsString();
      if (name == nullptr) {
        return Corrupt(Cat("numpy.dtype argument is a ", args[0]->KindName(), ", expected str"));
      }
      std::optional<NumpyDType> t = ParseDTypeName(*name);
      if (!t) {
        return UnimplementedError(Cat(OpName(op_), " at byte ", op_pos_, ": numpy dtype '",
                                      Printable(*name),
                                      "' is not supported (only f4, f8, i4, i8)"));
      }
      return PushNew(*t);
    }
    case Callable::kReconstruct: {
      if (args.size() != 3) {
        return Corrupt(Cat(qual, " takes 3 arguments, got ", args.size()));
      }
      const PyGlobal* sub = args[0]->AsGlobal();
      if (sub == nullptr || LookUpGlobal(sub->module, sub->name) != Callable::kNdArray) {
        return Corrupt(
            Cat(qual, " argument 0 is a ", args[0]->KindName(), ", expected numpy.ndarray"));
      }
      if (args[1]->AsTuple() == nullptr) {
        return Corrupt(Cat(qual, " shape is a ", args[1]->KindName(), ", expected a tuple"));
      }
      // The array is filled by the BUILD that follows; until then it is empty.
      NdArray a;
      a.shape = {0};
      ASSIGN_OR_RETURN(PyRef obj, New(std::move(a)));
      InfoOf(obj)->pending_array = true;
      pending_arrays_.emplace_back(obj, op_pos_);
      return Push(std::move(obj));
    }
    case Callable::kCodecsEncode: {
      if (args.size() != 2) {
        return UnimplementedError(Cat(OpName(op_), " at byte ", op_pos_, ": _codecs.encode with ",
                                      args.size(),
                                      " arguments; only encode(str, 'latin1') is "
                                      "supported"));
      }
      const std::string* text = args[0]->AsString();
      const std::string* enc = args[1]->AsString();
      if (text == nullptr || enc == nullptr) {
        return Corrupt("_codecs.encode expects (str, str)");
      }
      if (*enc != "latin1" && *enc != "latin-1") {
        return UnimplementedError(Cat(OpName(op_), " at byte ", op_pos_, ": _codecs.encode to '",
                                      Printable(*enc), "'; only latin1 is supported"));
      }
      PyBytes b;
      if (!Utf8ToLatin1(*text, &b.data)) {
        return Corrupt("_codecs.encode: the text has characters beyond latin-1");
      }
      RETURN_IF_ERROR(Charge(b.data.size()));
      return PushNew(std::move(b));
    }
    case Callable::kRebuildTensor:
    case Callable::kRebuildTensorV2: {
      ASSIGN_OR_RETURN(PyRef t, RebuildTensor(args, id == Callable::kRebuildTensorV2));
      return Push(std::move(t));
    }
    case Callable::kRebuildParameter: {
      if (args.size() != 3) return Corrupt(Cat(qual, " takes 3 arguments, got ", args.size()));
      ObjectInfo* info = InfoOf(args[0]);
      if (args[0]->AsTorchTensor() == nullptr || info == nullptr || info->storage) {
        return Corrupt(Cat(qual, " argument 0 is a ", args[0]->KindName(),
                           ", expected a tensor from _rebuild_tensor*"));
      }
      if (!std::holds_alternative<bool>(args[1]->value)) {
        return Corrupt(Cat(qual, " requires_grad is a ", args[1]->KindName(), ", expected bool"));
      }
      if (args[2]->AsDict() == nullptr) {
        return Corrupt(
            Cat(qual, " backward_hooks is a ", args[2]->KindName(), ", expected an OrderedDict"));
      }
      return Push(args[0]);
    }
    case Callable::kNdArray:
    case Callable::kFloatStorage:
    case Callable::kDoubleStorage:
    case Callable::kIntStorage:
    case Callable::kLongStorage:
      return UnimplementedError(
          Cat(OpName(op_), " at byte ", op_pos_, ": calling ", qual, " directly is not supported"));
  }
  return InternalError("unhandled allow-list entry");
}

Status Unpickler::BuildArray(const PyRef& target, const PyTuple& state) {
  // numpy's ndarray.__setstate__: (version, shape, dtype, is_fortran, rawdata)
  // or the older form without version.
  const std::size_t base = state.items.size() == 5 ? 1 : 0;
  if (state.items.size() != 4 && state.items.size() != 5) {
    return Corrupt(Cat("ndarray state has ", state.items.size(), " fields, expected 4 or 5"));
  }
  auto shape = IntTuple(state.items[base]);
  if (!shape.ok()) return Corrupt(Cat("ndarray shape is ", shape.status().message()));
  const PyObject& dtype_obj = *state.items[base + 1];
  const NumpyDType* dtype = std::get_if<NumpyDType>(&dtype_obj.value);
  if (dtype == nullptr) {
    return Corrupt(Cat("ndarray dtype is a ", dtype_obj.KindName(), ", expected numpy.dtype"));
  }
  const PyObject& fortran_obj = *state.items[base + 2];
  bool fortran;
  if (const bool* b = std::get_if<bool>(&fortran_obj.value)) {
    fortran = *b;
  } else if (const std::int64_t* i = fortran_obj.AsInt()) {
    fortran = *i != 0;
  } else {
    return Corrupt(Cat("ndarray is_fortran is a ", fortran_obj.KindName(), ", expected bool"));
  }
  NdArray out;
  out.dtype = dtype->dtype;
  out.shape = std::move(*shape);
  const std::int64_t numel = out.NumElements();
  std::int64_t nbytes;
  const std::int64_t itemsize = DTypeSize(out.dtype);
  if (numel < 0 || __builtin_mul_overflow(numel, itemsize, &nbytes)) {
    return Corrupt(Cat("ndarray shape ", out.ShapeString(), " overflows int64"));
  }
  const PyObject& raw_obj = *state.items[base + 3];
  const std::vector<std::uint8_t>* raw = nullptr;
  std::vector<std::uint8_t> latin1;
  if (const PyBytes* b = std::get_if<PyBytes>(&raw_obj.value)) {
    raw = &b->data;
  } else if (const std::string* s = raw_obj.AsString()) {
    if (!Utf8ToLatin1(*s, &latin1)) {
      return Corrupt("ndarray rawdata str has characters beyond latin-1");
    }
    raw = &latin1;
  } else if (raw_obj.AsList() != nullptr) {
    return UnimplementedError(
        Cat(OpName(op_), " at byte ", op_pos_, ": numpy object arrays are not supported"));
  } else {
    return Corrupt(Cat("ndarray rawdata is a ", raw_obj.KindName(), ", expected bytes"));
  }
  if (static_cast<std::uint64_t>(nbytes) != raw->size()) {
    return DataLossError(Cat(OpName(op_), " at byte ", op_pos_, ": ndarray of shape ",
                             out.ShapeString(), " and dtype ", DTypeName(out.dtype), " needs ",
                             numel, " x ", itemsize, " = ", nbytes,
                             " bytes of data, but the pickle holds ", raw->size()));
  }
  RETURN_IF_ERROR(Charge(raw->size()));
  const bool swap = dtype->big_endian != (std::endian::native == std::endian::big);
  const std::size_t n = static_cast<std::size_t>(numel);
  const std::size_t isz = static_cast<std::size_t>(itemsize);
  if (!fortran || out.shape.size() < 2) {
    out.data = *raw;
  } else {
    // Walk C order with an odometer and fetch each element from its
    // column-major position.
    out.data.resize(raw->size());
    const std::size_t nd = out.shape.size();
    std::vector<std::int64_t> idx(nd, 0);
    std::vector<std::size_t> fstride(nd);
    std::size_t s = 1;
    for (std::size_t k = 0; k < nd; ++k) {
      fstride[k] = s;
      s *= static_cast<std::size_t>(out.shape[k]);
    }
    std::size_t src = 0;
    for (std::size_t c = 0; c < n; ++c) {
      std::memcpy(out.data.data() + c * isz, raw->data() + src * isz, isz);
      for (std::size_t k = nd; k-- > 0;) {
        if (++idx[k] < out.shape[k]) {
          src += fstride[k];
          break;
        }
        src -= fstride[k] * static_cast<std::size_t>(idx[k] - 1);
        idx[k] = 0;
      }
    }
  }
  if (swap) {
    for (std::size_t i = 0; i < n; ++i) {
      std::reverse(out.data.begin() + i * isz, out.data.begin() + (i + 1) * isz);
    }
  }
  target->value = std::move(out);
  return OkStatus();
}

Status Unpickler::Build(const PyRef& target, const PyRef& state) {
  ObjectInfo* info = InfoOf(target);
  if (std::holds_alternative<NdArray>(target->value)) {
    if (info == nullptr || !info->pending_array) {
      return Corrupt("BUILD on an ndarray that is already filled");
    }
    const PyTuple* t = state->AsTuple();
    if (t == nullptr) {
      return Corrupt(Cat("ndarray state is a ", state->KindName(), ", expected a tuple"));
    }
    RETURN_IF_ERROR(BuildArray(target, *t));
    info->pending_array = false;
    return OkStatus();
  }
  if (NumpyDType* d = std::get_if<NumpyDType>(&target->value)) {
    // numpy's dtype.__setstate__: (version, byteorder, subarray, names, fields, ...).
    const PyTuple* t = state->AsTuple();
    if (t == nullptr || t->items.size() < 5) {
      return Corrupt("numpy dtype state is not a tuple of at least 5 fields");
    }
    const std::string* order = t->items[1]->AsString();
    if (order == nullptr || order->size() != 1 ||
        std::string_view("<>|=").find((*order)[0]) == std::string_view::npos) {
      return Corrupt("numpy dtype byte order is not one of '<', '>', '|', '='");
    }
    for (int k = 2; k <= 4; ++k) {
      if (!t->items[k]->IsNone()) {
        return UnimplementedError(Cat(OpName(op_), " at byte ", op_pos_,
                                      ": structured and subarray numpy dtypes are not supported"));
      }
    }
    const char c = (*order)[0];
    if (c == '>') {
      d->big_endian = true;
    } else if (c == '<') {
      d->big_endian = false;
    } else {
      // '|' (not applicable) and '=' (native) both mean host order.
      d->big_endian = std::endian::native == std::endian::big;
    }
    return OkStatus();
  }
  if (std::holds_alternative<PyDict>(target->value)) {
    // state_dict's `_metadata` attribute (a dict, or (dict, slots)); not items.
    if (!state->IsNone() && state->AsDict() == nullptr && state->AsTuple() == nullptr) {
      return Corrupt(Cat("dict state is a ", state->KindName(), ", expected a dict"));
    }
    return OkStatus();
  }
  return Corrupt(Cat("BUILD on a ", target->KindName(), " is not supported"));
}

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

}  // namespace

StatusOr<PickleResult> ParsePickle(std::span<const std::uint8_t> data, const PickleLimits& limits) {
  Unpickler u(data, limits);
  return u.Run();
}

}  // namespace sddpg::formats
