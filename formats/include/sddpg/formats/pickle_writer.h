// Writes checkpoints in the SDDPG reference's pickle format (SDDPG.md 1): a
// pickle of a Python list of numpy float32 arrays, one `*_weights.p` file
// ((out, in) arrays) and one `*_bias.p` file ((out,) arrays).
//
// The pickle is protocol 2, the newest one that Python 2 and every Python 3
// can load, written exactly the way Python 3's pickler writes
// `[np.array(..., dtype=np.float32), ...]` at protocol 2 except that it sets
// no memo entries (which only let a pickle refer back to an object it has
// already written; nothing here is written twice). Each array is
//   numpy.core.multiarray._reconstruct(numpy.ndarray, (0,), b'b')
//   .__setstate__((1, shape, dtype('f4') with state (3, '<', ...), False, raw))
// with the raw little-endian float32 bytes stored as
// `_codecs.encode(<the bytes as latin-1 text>, 'latin1')`, Python 3's
// protocol-2 spelling of bytes. `pickle.load` in Python 3 with numpy reads it
// without an `encoding=` argument, and formats::ReadSddpgCheckpoint reads it
// through the restricted reader (every global used here is on its allow-list).
#ifndef SDDPG_FORMATS_PICKLE_WRITER_H_
#define SDDPG_FORMATS_PICKLE_WRITER_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::formats {

struct Float32ArrayView {
  std::vector<std::int64_t> shape;  // C order; empty for a 0-d array
  std::span<const float> values;    // product(shape) values
};

// InvalidArgument when a shape has a negative or too large (> 2^31 - 1)
// dimension, more than 32 dimensions, or does not match its value count.
StatusOr<std::vector<std::uint8_t>> PickleFloat32ArrayList(
    std::span<const Float32ArrayView> arrays);

struct SddpgPickles {
  std::vector<std::uint8_t> weights;  // list of (out, in) arrays
  std::vector<std::uint8_t> bias;     // list of (out,) arrays
};
// The two pickles of a chain of dense layers (SanModel or AnnModel layers).
StatusOr<SddpgPickles> SerializeSddpgCheckpoint(std::span<const ir::DenseLayer> layers);
// Writes both files (each atomically).
Status WriteSddpgCheckpoint(std::span<const ir::DenseLayer> layers, const std::string& weights_path,
                            const std::string& bias_path);

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_PICKLE_WRITER_H_
