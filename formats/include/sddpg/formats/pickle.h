// A restricted pickle reader: it rebuilds plain data, numpy arrays and
// PyTorch tensor references, and nothing else.
//
// Checkpoints are untrusted input, and Python's pickle is a program that can
// call any importable function. This reader interprets the opcodes of
// protocols 0 to 4 itself and resolves GLOBAL / STACK_GLOBAL only against a
// fixed allow-list, whose entries it implements in C++. Any other global is
// refused with PermissionDenied naming it ("refusing to load: pickle calls
// os.system"). Nothing is ever imported or executed, and limits on depth,
// object count and memory keep hostile input from exhausting the machine.
//
// The allow-list (everything else is refused):
//   numpy.core.multiarray._reconstruct, numpy._core.multiarray._reconstruct,
//   numpy.ndarray, numpy.dtype               -> NdArray (f4/f8/i4/i8, < > | =,
//                                               C or Fortran order)
//   _codecs.encode (latin1 / latin-1 only)  -> bytes (protocol-2 numpy pickles)
//   collections.OrderedDict                  -> Dict (insertion order kept)
//   torch._utils._rebuild_tensor, torch._utils._rebuild_tensor_v2,
//   torch._utils._rebuild_parameter          -> TorchTensorRef
//   torch.{Float,Double,Int,Long}Storage     -> storage types in persistent ids
//
// Python semantics kept (and where this reader is stricter than pickle):
//   - STRING / BINSTRING / SHORT_BINSTRING (Python 2 str) are decoded as
//     latin-1, as `pickle.load(f, encoding="latin1")` does, so every
//     std::string in a result is UTF-8 text. numpy's BUILD encodes a str
//     rawdata back to latin-1, which recovers the original bytes.
//   - Sets and frozensets become PyList.
//   - BUILD on a dict (torch's state_dict sets `_metadata` this way) is
//     accepted and its state is ignored: attributes are not items.
//   - A persistent id must be a torch storage tuple ('storage', <Storage
//     class>, key, location, numel[, None]); one that no _rebuild_tensor*
//     consumes appears as a 1-D TorchTensorRef over the whole storage.
//   - Cycles are impossible: a list or dict that has been placed inside
//     another container may not be mutated afterwards (Python's pickler
//     never does this for acyclic data), and a container cannot be inserted
//     into itself. Nesting depth is therefore exact and bounded by
//     PickleLimits::max_nesting_depth, which also bounds the recursion of
//     PyObject's destructor.
//   - After STOP exactly one value and no MARK may be left on the stack, and
//     every ndarray made by _reconstruct must have been filled by BUILD.
#ifndef SDDPG_FORMATS_PICKLE_H_
#define SDDPG_FORMATS_PICKLE_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/formats/ndarray.h"

namespace sddpg::formats {

struct PyObject;
using PyRef = std::shared_ptr<PyObject>;

struct PyNone {};
using PyList = std::vector<PyRef>;
struct PyTuple {
  std::vector<PyRef> items;
};
// Insertion-ordered; keys compare by value (ints, strings, bytes, None, bools).
struct PyDict {
  std::vector<std::pair<PyRef, PyRef>> items;
};
struct PyBytes {
  std::vector<std::uint8_t> data;
};
// A tensor whose data lives in a storage outside the pickle: the legacy .pt
// file's trailing storages or the zip archive's data/<key> entries.
struct TorchTensorRef {
  DType dtype = DType::kFloat32;    // from the storage type (FloatStorage -> f4)
  std::string storage_key;          // persistent id key
  std::int64_t storage_numel = 0;   // elements in the storage, as the pid states
  std::int64_t storage_offset = 0;  // in elements
  std::vector<std::int64_t> shape;
  std::vector<std::int64_t> stride;  // in elements
};

// An int outside int64 (LONG, LONG1, LONG4 opcodes). Two's complement,
// little-endian, minimal length (no redundant 0x00 / 0xff sign bytes), so two
// values are equal exactly when their bytes are. Ints that fit in int64 are
// always std::int64_t, never PyBigInt. Example: the legacy torch magic number
// 0x1950a86a20f9469cfc6c is le_bytes {0x6c, 0xfc, 0x9c, 0x46, 0xf9, 0x20,
// 0x6a, 0xa8, 0x50, 0x19}.
struct PyBigInt {
  std::vector<std::uint8_t> le_bytes;
  bool operator==(const PyBigInt&) const = default;
};
// An allow-listed class or function held as a value, e.g. torch.FloatStorage
// inside a persistent id, or numpy.ndarray as _reconstruct's argument.
struct PyGlobal {
  std::string module;
  std::string name;
};
// A numpy dtype object on its own (inside arrays the dtype is NdArray::dtype).
struct NumpyDType {
  DType dtype = DType::kFloat32;
  bool big_endian = false;
};

struct PyObject {
  // New alternatives are only ever appended.
  std::variant<PyNone, bool, std::int64_t, double, std::string, PyBytes, PyTuple, PyList, PyDict,
               NdArray, TorchTensorRef, PyBigInt, PyGlobal, NumpyDType>
      value;

  bool IsNone() const { return std::holds_alternative<PyNone>(value); }
  // Typed accessors: nullptr when the object holds another kind.
  const std::string* AsString() const { return std::get_if<std::string>(&value); }
  const std::int64_t* AsInt() const { return std::get_if<std::int64_t>(&value); }
  const PyList* AsList() const { return std::get_if<PyList>(&value); }
  const PyTuple* AsTuple() const { return std::get_if<PyTuple>(&value); }
  const PyDict* AsDict() const { return std::get_if<PyDict>(&value); }
  const NdArray* AsNdArray() const { return std::get_if<NdArray>(&value); }
  const TorchTensorRef* AsTorchTensor() const { return std::get_if<TorchTensorRef>(&value); }
  const PyBigInt* AsBigInt() const { return std::get_if<PyBigInt>(&value); }
  const PyGlobal* AsGlobal() const { return std::get_if<PyGlobal>(&value); }
  // "list", "dict", "ndarray", ...: for error messages. Not recursive.
  std::string KindName() const;
};

struct PickleLimits {
  std::size_t max_nesting_depth = 256;                 // containers inside containers
  std::size_t max_objects = 1u << 22;                  // objects created in one pickle
  std::size_t max_total_bytes = std::size_t{1} << 31;  // strings, bytes, array data
};

struct PickleResult {
  PyRef value;
  std::size_t bytes_consumed = 0;  // offset just past the STOP opcode
};

// Parses one pickle starting at data[0] and stopping at its STOP opcode.
// Errors: OutOfRange for truncated input, DataLoss for malformed opcodes or
// stack misuse, PermissionDenied for globals outside the allow-list,
// ResourceExhausted when a limit is hit, Unimplemented for protocol 5.
StatusOr<PickleResult> ParsePickle(std::span<const std::uint8_t> data,
                                   const PickleLimits& limits = {});

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_PICKLE_H_
