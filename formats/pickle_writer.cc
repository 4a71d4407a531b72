#include "sddpg/formats/pickle_writer.h"

#include <bit>
#include <cstring>
#include <string_view>

#include "sddpg/base/file_util.h"

namespace sddpg::formats {
namespace {

constexpr std::int64_t kMaxDimension = 0x7fffffff;
constexpr std::size_t kMaxDimensions = 32;

class PickleBuilder {
 public:
  void Op(std::uint8_t op) { out_.push_back(op); }
  void Raw(std::string_view text) { out_.insert(out_.end(), text.begin(), text.end()); }
  void Global(std::string_view module, std::string_view name) {
    Op('c');
    Raw(module);
    Op('\n');
    Raw(name);
    Op('\n');
  }
  // Python's save_long for protocol >= 1 (values here are never negative).
  void Int(std::int64_t value) {
    if (value >= 0 && value <= 0xff) {
      Op('K');
      Op(static_cast<std::uint8_t>(value));
    } else if (value >= 0 && value <= 0xffff) {
      Op('M');
      Op(static_cast<std::uint8_t>(value & 0xff));
      Op(static_cast<std::uint8_t>(value >> 8));
    } else {
      Op('J');
      Le32(static_cast<std::uint32_t>(static_cast<std::int32_t>(value)));
    }
  }
  // BINUNICODE of UTF-8 text.
  void Unicode(std::string_view utf8) {
    Op('X');
    Le32(static_cast<std::uint32_t>(utf8.size()));
    Raw(utf8);
  }
  // Python 3 bytes at protocol < 3: _codecs.encode(bytes.decode('latin1'), 'latin1').
  void Bytes(std::span<const std::uint8_t> data) {
    Global("_codecs", "encode");
    std::string utf8;
    utf8.reserve(data.size() * 2);
    for (std::uint8_t b : data) {
      if (b < 0x80) {
        utf8.push_back(static_cast<char>(b));
      } else {  // U+0080..U+00FF in two UTF-8 bytes
        utf8.push_back(static_cast<char>(0xc0 | (b >> 6)));
        utf8.push_back(static_cast<char>(0x80 | (b & 0x3f)));
      }
    }
    Unicode(utf8);
    Unicode("latin1");
    Op(0x86);  // TUPLE2
    Op('R');   // REDUCE
  }
  // A tuple of ints: the short TUPLE1..3 opcodes, MARK ... TUPLE beyond.
  void IntTuple(const std::vector<std::int64_t>& values) {
    if (values.empty()) {
      Op(')');  // EMPTY_TUPLE
      return;
    }
    const bool short_form = values.size() <= 3;
    if (!short_form) Op('(');
    for (std::int64_t v : values) Int(v);
    if (short_form) {
      Op(static_cast<std::uint8_t>(0x85 + values.size() - 1));  // TUPLE1/2/3
    } else {
      Op('t');
    }
  }
  std::vector<std::uint8_t> Take() { return std::move(out_); }

 private:
  void Le32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::vector<std::uint8_t> out_;
};

void WriteArray(const Float32ArrayView& array, PickleBuilder& p) {
  p.Global("numpy.core.multiarray", "_reconstruct");
  p.Global("numpy", "ndarray");
  p.Int(0);
  p.Op(0x85);  // TUPLE1: (0,)
  p.Bytes(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>("b"), 1));
  p.Op(0x87);  // TUPLE3
  p.Op('R');
  // __setstate__((version 1, shape, dtype, is_fortran, raw data))
  p.Op('(');
  p.Int(1);
  p.IntTuple(array.shape);
  p.Global("numpy", "dtype");
  p.Unicode("f4");
  p.Op(0x89);  // NEWFALSE: align
  p.Op(0x88);  // NEWTRUE: copy
  p.Op(0x87);
  p.Op('R');
  // dtype state (3, '<', None, None, None, -1, -1, 0): little-endian f4.
  p.Op('(');
  p.Int(3);
  p.Unicode("<");
  p.Op('N');
  p.Op('N');
  p.Op('N');
  p.Op('J');
  for (int i = 0; i < 4; ++i) p.Op(0xff);
  p.Op('J');
  for (int i = 0; i < 4; ++i) p.Op(0xff);
  p.Int(0);
  p.Op('t');
  p.Op('b');   // BUILD
  p.Op(0x89);  // not Fortran order
  std::vector<std::uint8_t> raw(array.values.size() * sizeof(float));
  // The pickle stores little-endian floats ('<'); so does every target we build for.
  static_assert(std::endian::native == std::endian::little);
  if (!raw.empty()) std::memcpy(raw.data(), array.values.data(), raw.size());
  p.Bytes(raw);
  p.Op('t');
  p.Op('b');
}

}  // namespace

StatusOr<std::vector<std::uint8_t>> PickleFloat32ArrayList(
    std::span<const Float32ArrayView> arrays) {
  for (std::size_t i = 0; i < arrays.size(); ++i) {
    const Float32ArrayView& a = arrays[i];
    const std::string what = "array " + std::to_string(i);
    if (a.shape.size() > kMaxDimensions) {
      return InvalidArgumentError(what + ": " + std::to_string(a.shape.size()) +
                                  " dimensions, at most " + std::to_string(kMaxDimensions));
    }
    std::uint64_t count = 1;
    for (std::int64_t d : a.shape) {
      if (d < 0 || d > kMaxDimension) {
        return InvalidArgumentError(what + ": dimension " + std::to_string(d) +
                                    " outside [0, 2^31 - 1]");
      }
      constexpr std::uint64_t kMaxElements = std::uint64_t{1} << 40;
      if (d > 0 && count > kMaxElements / static_cast<std::uint64_t>(d)) {
        return InvalidArgumentError(what + ": more than 2^40 elements");
      }
      count *= static_cast<std::uint64_t>(d);
    }
    if (count != a.values.size()) {
      return InvalidArgumentError(what + ": shape holds " + std::to_string(count) + " values but " +
                                  std::to_string(a.values.size()) + " were given");
    }
  }
  PickleBuilder p;
  p.Op(0x80);  // PROTO 2
  p.Op(2);
  p.Op(']');  // EMPTY_LIST
  // Python appends one item with APPEND and batches with MARK ... APPENDS.
  if (arrays.size() > 1) p.Op('(');
  for (const Float32ArrayView& a : arrays) WriteArray(a, p);
  if (arrays.size() == 1) p.Op('a');
  if (arrays.size() > 1) p.Op('e');
  p.Op('.');
  return p.Take();
}

StatusOr<SddpgPickles> SerializeSddpgCheckpoint(std::span<const ir::DenseLayer> layers) {
  std::vector<Float32ArrayView> weights, bias;
  for (const ir::DenseLayer& layer : layers) {
    weights.push_back({{layer.outputs, layer.inputs}, layer.weights});
    bias.push_back({{layer.outputs}, layer.bias});
  }
  SddpgPickles out;
  ASSIGN_OR_RETURN(out.weights, PickleFloat32ArrayList(weights));
  ASSIGN_OR_RETURN(out.bias, PickleFloat32ArrayList(bias));
  return out;
}

Status WriteSddpgCheckpoint(std::span<const ir::DenseLayer> layers, const std::string& weights_path,
                            const std::string& bias_path) {
  ASSIGN_OR_RETURN(const SddpgPickles pickles, SerializeSddpgCheckpoint(layers));
  RETURN_IF_ERROR(WriteFileAtomically(weights_path, pickles.weights));
  return WriteFileAtomically(bias_path, pickles.bias);
}

}  // namespace sddpg::formats
