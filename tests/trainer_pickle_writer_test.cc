// formats::PickleFloat32ArrayList / WriteSddpgCheckpoint: the bytes of a
// hand-worked case, round trips through our own restricted reader, and (when
// Debian's python3-numpy is installed) through Python's pickle.load.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/base/file_util.h"
#include "sddpg/formats/pickle_writer.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg::formats {
namespace {

std::vector<std::uint8_t> Bytes(const std::string& s) { return {s.begin(), s.end()}; }

// Declares `const auto& name` bound to the value of a StatusOr that must be OK.
#define ASSERT_OK_AND_BIND(name, expr) \
  auto name##_or = (expr);             \
  ASSERT_OK(name##_or.status());       \
  const auto& name = name##_or.value()

TEST(PickleWriterTest, OneSmallArrayHandWorked) {
  const std::vector<float> values = {1.0f, -2.0f};  // 00 00 80 3f, 00 00 00 c0
  const std::vector<Float32ArrayView> arrays = {{{2}, values}};
  ASSERT_OK_AND_BIND(got, PickleFloat32ArrayList(arrays));
  std::string want;
  want += "\x80\x02";  // PROTO 2
  want += "]";         // EMPTY_LIST
  want += "cnumpy.core.multiarray\n_reconstruct\n";
  want += "cnumpy\nndarray\n";
  want += std::string("K\x00\x85", 3);  // (0,)
  want += "c_codecs\nencode\n";
  want += std::string(
      "X\x01\x00\x00\x00"
      "b",
      6);
  want += std::string(
      "X\x06\x00\x00\x00"
      "latin1",
      11);
  want += "\x86R";  // TUPLE2 REDUCE: b'b'
  want += "\x87R";  // TUPLE3 REDUCE: _reconstruct(ndarray, (0,), b'b')
  want += "(K\x01";
  want += "K\x02\x85";  // shape (2,)
  want += "cnumpy\ndtype\n";
  want += std::string(
      "X\x02\x00\x00\x00"
      "f4",
      7);
  want += "\x89\x88\x87R";  // ('f4', False, True) REDUCE
  want += std::string("(K\x03X\x01\x00\x00\x00<NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb", 26);
  want += "\x89";  // not Fortran
  // The 8 raw bytes as latin-1 text in UTF-8: 0x80 -> c2 80, 0xc0 -> c3 80.
  want += "c_codecs\nencode\n";
  want += std::string("X\x0a\x00\x00\x00\x00\x00\xc2\x80\x3f\x00\x00\x00\xc3\x80", 15);
  want += std::string(
      "X\x06\x00\x00\x00"
      "latin1",
      11);
  want += "\x86R";
  want += "tb";  // state tuple, BUILD
  want += "a.";  // APPEND, STOP
  EXPECT_EQ(got, Bytes(want));
}

TEST(PickleWriterTest, RejectsShapeThatDoesNotMatchValues) {
  const std::vector<float> values = {1, 2, 3};
  const std::vector<Float32ArrayView> arrays = {{{2, 2}, values}};
  EXPECT_STATUS(PickleFloat32ArrayList(arrays).status(), StatusCode::kInvalidArgument,
                "array 0: shape holds 4 values but 3 were given");
  const std::vector<Float32ArrayView> negative = {{{-1}, values}};
  EXPECT_STATUS(PickleFloat32ArrayList(negative).status(), StatusCode::kInvalidArgument,
                "dimension -1");
}

std::vector<ir::DenseLayer> TinyChain() {
  std::vector<ir::DenseLayer> layers;
  const int sizes[] = {24, 3, 300, 3, 2};  // 300 exercises BININT2 shapes
  for (int k = 0; k < 4; ++k) {
    ir::DenseLayer d;
    d.name = "fc" + std::to_string(k + 1);
    d.inputs = sizes[k];
    d.outputs = sizes[k + 1];
    for (int i = 0; i < d.inputs * d.outputs; ++i) {
      // Values whose bytes cover 0x00..0xff, including high bytes.
      d.weights.push_back(static_cast<float>((i * 37 % 201) - 100) / 64.0f + 1e-7f * i);
    }
    for (int j = 0; j < d.outputs; ++j) d.bias.push_back(-0.25f * j + 0.125f * k);
    layers.push_back(std::move(d));
  }
  return layers;
}

TEST(PickleWriterTest, OurReaderLoadsWhatWeWrite) {
  const std::string dir = sddpg::testing::TestTempDir();
  const std::vector<ir::DenseLayer> layers = TinyChain();
  ASSERT_OK(WriteSddpgCheckpoint(layers, dir + "/w.p", dir + "/b.p"));
  ASSERT_OK_AND_BIND(model, ReadSddpgCheckpoint(dir + "/w.p", dir + "/b.p"));
  ASSERT_EQ(model.layers.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(model.layers[k].dense.inputs, layers[k].inputs);
    EXPECT_EQ(model.layers[k].dense.outputs, layers[k].outputs);
    EXPECT_EQ(model.layers[k].dense.weights, layers[k].weights) << "layer " << k;
    EXPECT_EQ(model.layers[k].dense.bias, layers[k].bias) << "layer " << k;
  }
}

bool SystemPythonHasNumpy() {
  return std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
}

TEST(PickleWriterTest, PythonPickleLoadReadsIt) {
  if (!SystemPythonHasNumpy()) {
    // scripts/setup installs python3-numpy, so in CI its absence is a failure.
    if (sddpg::testing::RunningInCi()) GTEST_FAIL() << "/usr/bin/python3 with numpy not installed";
    GTEST_SKIP() << "/usr/bin/python3 with numpy not installed";
  }
  const std::string dir = sddpg::testing::TestTempDir();
  const std::vector<ir::DenseLayer> layers = TinyChain();
  ASSERT_OK(WriteSddpgCheckpoint(layers, dir + "/w.p", dir + "/b.p"));
  // Python prints shape, dtype and the exact sum of each array.
  const std::string script = dir + "/load.py";
  ASSERT_OK(WriteFileAtomically(
      script,
      "import pickle, sys\n"
      "for name in sys.argv[1:]:\n"
      "    arrays = pickle.load(open(name, 'rb'))\n"
      "    for a in arrays:\n"
      "        print(a.shape, a.dtype, repr(float(a.astype('float64').sum())))\n"));
  const std::string out = dir + "/out.txt";
  ASSERT_EQ(std::system(("/usr/bin/python3 " + script + " " + dir + "/w.p " + dir + "/b.p > " +
                         out + " 2>&1")
                            .c_str()),
            0);
  ASSERT_OK_AND_BIND(text, ReadFileBytes(out));
  // Compare line by line: shape and dtype exactly, sums within 1e-9.
  std::vector<std::string> got_lines, want_lines;
  std::string cur;
  for (std::uint8_t c : text) {
    if (c == '\n') {
      got_lines.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(static_cast<char>(c));
    }
  }
  ASSERT_EQ(got_lines.size(), 8u) << std::string(text.begin(), text.end());
  int line = 0;
  for (int pass = 0; pass < 2; ++pass) {
    for (const ir::DenseLayer& d : layers) {
      const std::vector<float>& v = pass == 0 ? d.weights : d.bias;
      double sum = 0;
      for (float x : v) sum += x;
      const std::string& g = got_lines[line++];
      const std::string shape = pass == 0 ? "(" + std::to_string(d.outputs) + ", " +
                                                std::to_string(d.inputs) + ") float32 "
                                          : "(" + std::to_string(d.outputs) + ",) float32 ";
      ASSERT_EQ(g.substr(0, shape.size()), shape);
      EXPECT_NEAR(std::strtod(g.c_str() + shape.size(), nullptr), sum, 1e-9) << g;
    }
  }
}

}  // namespace
}  // namespace sddpg::formats
