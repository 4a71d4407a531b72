#include "sddpg/formats/sddpg_checkpoint.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "sddpg/base/file_util.h"
#include "sddpg/formats/checkpoint.h"
#include "test_util.h"

namespace sddpg::formats {
namespace {

// Finds the single BINBYTES opcode ('B' + little-endian uint32 length) that
// carries `payload_bytes` of array data, and returns the offset of the data.
// This reads the file's bytes directly, independently of the pickle reader.
std::size_t FindBinBytesPayload(const std::vector<std::uint8_t>& file, std::uint32_t payload_bytes,
                                int* hits) {
  const std::uint8_t pattern[5] = {'B', static_cast<std::uint8_t>(payload_bytes),
                                   static_cast<std::uint8_t>(payload_bytes >> 8),
                                   static_cast<std::uint8_t>(payload_bytes >> 16),
                                   static_cast<std::uint8_t>(payload_bytes >> 24)};
  std::size_t found = 0;
  *hits = 0;
  for (std::size_t i = 0; i + sizeof(pattern) <= file.size(); ++i) {
    if (std::memcmp(file.data() + i, pattern, sizeof(pattern)) == 0) {
      found = i + sizeof(pattern);
      ++*hits;
    }
  }
  return found;
}

float LittleEndianFloat(const std::vector<std::uint8_t>& file, std::size_t offset) {
  const std::uint32_t bits = static_cast<std::uint32_t>(file[offset]) |
                             static_cast<std::uint32_t>(file[offset + 1]) << 8 |
                             static_cast<std::uint32_t>(file[offset + 2]) << 16 |
                             static_cast<std::uint32_t>(file[offset + 3]) << 24;
  float value;
  std::memcpy(&value, &bits, sizeof(value));
  return value;
}

class ReferenceCheckpointTest : public ::testing::Test {
 protected:
  const std::string weights_ = testing::ReferencePath("sddpg_bw_5_weights.p");
  const std::string bias_ = testing::ReferencePath("sddpg_bw_5_bias.p");
};

TEST_F(ReferenceCheckpointTest, LoadsWithTheExactShapes) {
  SDDPG_REQUIRE_REFERENCE(weights_);
  auto model = ReadSddpgCheckpoint(weights_, bias_);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(model->ShapeString(), "24-256-256-256-2");
  ASSERT_EQ(model->layers.size(), 4u);
  const int outs[] = {256, 256, 256, 2};
  const int ins[] = {24, 256, 256, 256};
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(model->layers[k].dense.outputs, outs[k]);
    EXPECT_EQ(model->layers[k].dense.inputs, ins[k]);
    EXPECT_EQ(model->layers[k].dense.bias.size(), static_cast<std::size_t>(outs[k]));
    EXPECT_FLOAT_EQ(model->layers[k].neuron.threshold, 0.5f);
    EXPECT_FLOAT_EQ(model->layers[k].neuron.current_decay, 0.5f);
    EXPECT_FLOAT_EQ(model->layers[k].neuron.voltage_decay, 0.75f);
  }
  EXPECT_EQ(model->timesteps, 5);
  EXPECT_EQ(model->provenance.format, "sddpg-pickle");
}

TEST_F(ReferenceCheckpointTest, ValuesMatchTheRawBytes) {
  SDDPG_REQUIRE_REFERENCE(weights_);
  auto model = ReadSddpgCheckpoint(weights_, bias_);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  auto raw = ReadFileBytes(weights_);
  ASSERT_TRUE(raw.ok());

  // Layer 0 is (256, 24) float32: 24576 bytes, stored C-order little-endian.
  int hits = 0;
  const std::size_t layer0 = FindBinBytesPayload(*raw, 256 * 24 * 4, &hits);
  ASSERT_EQ(hits, 1);
  for (const auto& [row, col] : {std::pair{0, 0}, {0, 23}, {1, 0}, {100, 7}, {255, 23}}) {
    EXPECT_EQ(model->layers[0].dense.Weight(row, col),
              LittleEndianFloat(*raw, layer0 + 4 * (row * 24 + col)))
        << "row " << row << " col " << col;
  }
  // Layer 3 is (2, 256): 2048 bytes.
  const std::size_t layer3 = FindBinBytesPayload(*raw, 2 * 256 * 4, &hits);
  ASSERT_EQ(hits, 1);
  for (const auto& [row, col] : {std::pair{0, 0}, {1, 255}, {1, 17}}) {
    EXPECT_EQ(model->layers[3].dense.Weight(row, col),
              LittleEndianFloat(*raw, layer3 + 4 * (row * 256 + col)));
  }
}

TEST_F(ReferenceCheckpointTest, FirstLayerMaximumMatchesThePublishedScale) {
  SDDPG_REQUIRE_REFERENCE(weights_);
  auto model = ReadSddpgCheckpoint(weights_, bias_);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  // The compiler issue states layer 1's scale as 255 / 0.5470014.
  const auto& dense = model->layers[0].dense;
  EXPECT_NEAR(std::max(dense.MaxAbsWeight(), dense.MaxAbsBias()), 0.5470014f, 1e-7f);
}

TEST_F(ReferenceCheckpointTest, SwappedFilesGiveAClearError) {
  SDDPG_REQUIRE_REFERENCE(weights_);
  auto model = ReadSddpgCheckpoint(bias_, weights_);
  ASSERT_FALSE(model.ok());
  EXPECT_EQ(model.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(model.status().message().find("sddpg_bw_5_bias.p"), std::string::npos)
      << model.status().message();
  EXPECT_NE(model.status().message().find("expected 2-D"), std::string::npos);
}

TEST_F(ReferenceCheckpointTest, LoadActorCheckpointDetectsThePair) {
  SDDPG_REQUIRE_REFERENCE(weights_);
  EXPECT_EQ(*DetectFileFormat(weights_), FileFormat::kPickle);
  auto model = LoadActorCheckpoint({weights_, bias_});
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  ASSERT_TRUE(std::holds_alternative<ir::SanModel>(*model));
  auto single = LoadActorCheckpoint({weights_});
  EXPECT_EQ(single.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(single.status().message().find("WEIGHTS.p BIAS.p"), std::string::npos);
}

TEST_F(ReferenceCheckpointTest, TruncatedWeightsNeverCrash) {
  SDDPG_REQUIRE_REFERENCE(weights_);
  auto weights = ReadFileBytes(weights_);
  auto bias = ReadFileBytes(bias_);
  ASSERT_TRUE(weights.ok() && bias.ok());
  for (std::size_t length = 0; length < weights->size(); length += 997) {
    auto model = ParseSddpgCheckpoint(std::span(weights->data(), length), "w.p", *bias, "b.p");
    ASSERT_FALSE(model.ok()) << "length " << length;
    EXPECT_NE(model.status().message().find("w.p"), std::string::npos);
  }
}

// Hand-assembled protocol-2 pickles of lists of arrays, to test the chain
// checks without the reference data.
class SyntheticPickle {
 public:
  SyntheticPickle() { bytes_ = {0x80, 0x02, ']', '('}; }
  // numpy.core.multiarray._reconstruct(ndarray, (0,), b'b') then BUILD with
  // (1, shape, dtype('f4'), False, raw bytes).
  void AddArray(std::vector<int> shape, const std::vector<float>& values) {
    Text("cnumpy.core.multiarray\n_reconstruct\n");
    Text("cnumpy\nndarray\n");
    Byte('K'), Byte(0), Byte(0x85), Byte('C'), Byte(1), Byte('b'), Byte(0x87), Byte('R');
    Byte('('), Byte('K'), Byte(1);
    Byte('(');
    for (int d : shape) Byte('J'), Int32(d);
    Byte('t');
    Text("cnumpy\ndtype\n");
    Byte('X'), Int32(2), Text("f4"), Byte('K'), Byte(0), Byte('K'), Byte(1), Byte(0x87), Byte('R');
    Byte('('), Byte('K'), Byte(3), Byte('X'), Int32(1), Text("<"), Byte('N'), Byte('N'), Byte('N');
    Byte('J'), Int32(-1), Byte('J'), Int32(-1), Byte('K'), Byte(0), Byte('t'), Byte('b');
    Byte(0x89);
    Byte('B'), Int32(static_cast<int>(values.size() * 4));
    for (float v : values) {
      std::uint32_t bits;
      std::memcpy(&bits, &v, 4);
      Int32(static_cast<int>(bits));
    }
    Byte('t'), Byte('b');
  }
  std::vector<std::uint8_t> Finish() {
    std::vector<std::uint8_t> out = bytes_;
    out.push_back('e');
    out.push_back('.');
    return out;
  }

 private:
  void Byte(int b) { bytes_.push_back(static_cast<std::uint8_t>(b)); }
  void Text(const std::string& s) { bytes_.insert(bytes_.end(), s.begin(), s.end()); }
  void Int32(int v) {
    for (int i = 0; i < 4; ++i) Byte((static_cast<std::uint32_t>(v) >> (8 * i)) & 0xff);
  }
  std::vector<std::uint8_t> bytes_;
};

TEST(SyntheticCheckpointTest, TinyChainLoads) {
  SyntheticPickle weights, bias;
  weights.AddArray({2, 3}, {1, 2, 3, 4, 5, 6});
  weights.AddArray({1, 2}, {-1, 0.5f});
  bias.AddArray({2}, {0.25f, -0.25f});
  bias.AddArray({1}, {0.125f});
  auto model = ParseSddpgCheckpoint(weights.Finish(), "w.p", bias.Finish(), "b.p", 7);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(model->ShapeString(), "3-2-1");
  EXPECT_EQ(model->timesteps, 7);
  EXPECT_EQ(model->layers[0].dense.Weight(1, 0), 4.0f);
  EXPECT_EQ(model->layers[0].dense.Weight(0, 2), 3.0f);
  EXPECT_EQ(model->layers[1].dense.bias[0], 0.125f);
}

TEST(SyntheticCheckpointTest, BrokenChainNamesTheLayer) {
  SyntheticPickle weights, bias;
  weights.AddArray({2, 3}, {1, 2, 3, 4, 5, 6});
  weights.AddArray({1, 4}, {1, 2, 3, 4});  // takes 4 inputs, layer 0 gives 2
  bias.AddArray({2}, {0, 0});
  bias.AddArray({1}, {0});
  auto model = ParseSddpgCheckpoint(weights.Finish(), "w.p", bias.Finish(), "b.p");
  EXPECT_EQ(model.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(model.status().message().find("layer 1"), std::string::npos);
  EXPECT_NE(model.status().message().find("takes 4 inputs but the previous stage gives 2"),
            std::string::npos)
      << model.status().message();
}

TEST(SyntheticCheckpointTest, BiasLengthMismatchNamesBothFiles) {
  SyntheticPickle weights, bias;
  weights.AddArray({2, 3}, {1, 2, 3, 4, 5, 6});
  bias.AddArray({3}, {0, 0, 0});
  auto model = ParseSddpgCheckpoint(weights.Finish(), "w.p", bias.Finish(), "b.p");
  EXPECT_EQ(model.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(model.status().message().find("b.p: layer 0 bias has length 3"), std::string::npos)
      << model.status().message();
}

TEST(SyntheticCheckpointTest, NonFiniteWeightNamesTheIndex) {
  SyntheticPickle weights, bias;
  weights.AddArray({2, 3}, {1, 2, 3, 4, std::nanf(""), 6});
  bias.AddArray({2}, {0, 0});
  auto model = ParseSddpgCheckpoint(weights.Finish(), "w.p", bias.Finish(), "b.p");
  EXPECT_EQ(model.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(model.status().message().find("weight [1, 1] is not finite"), std::string::npos)
      << model.status().message();
}

TEST(SyntheticCheckpointTest, LayerCountMismatch) {
  SyntheticPickle weights, bias;
  weights.AddArray({2, 3}, {1, 2, 3, 4, 5, 6});
  weights.AddArray({1, 2}, {1, 2});
  bias.AddArray({2}, {0, 0});
  auto model = ParseSddpgCheckpoint(weights.Finish(), "w.p", bias.Finish(), "b.p");
  EXPECT_EQ(model.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(model.status().message().find("w.p holds 2 layers but b.p holds 1"), std::string::npos)
      << model.status().message();
}

}  // namespace
}  // namespace sddpg::formats
