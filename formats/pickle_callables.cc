// The pickle reader's allow-list: the only globals a pickle may name, and the
// C++ that stands in for each when REDUCE, NEWOBJ or BUILD calls it (numpy's
// _reconstruct and dtype, collections.OrderedDict, _codecs.encode, torch's
// storages, _rebuild_tensor* and _rebuild_parameter). Nothing else is ever
// resolved, imported or run.
#include <bit>
#include <cstring>
#include <optional>

#include "pickle_internal.h"

namespace sddpg::formats::pickle_internal {
namespace {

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

}  // namespace

Status Unpickler::PushGlobal(std::string_view module, std::string_view name) {
  if (!LookUpGlobal(module, name).has_value()) return Refuse(module, name);
  return PushNew(PyGlobal{std::string(module), std::string(name)});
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

}  // namespace sddpg::formats::pickle_internal
