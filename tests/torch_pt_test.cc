#include "sddpg/formats/torch_pt.h"

#include <zip.h>

#include <cstring>

#include <gtest/gtest.h>

#include "sddpg/base/file_util.h"
#include "sddpg/formats/checkpoint.h"
#include "test_util.h"

namespace sddpg::formats {
namespace {

// The layout the reference's DDPG actors have: 22 (or 24) -> 256 -> 256 -> 256 -> 2.
void ExpectDdpgKeysAndShapes(const TorchStateDict& state, int inputs) {
  const std::vector<std::pair<std::string, std::vector<std::int64_t>>> expected = {
      {"fc1.weight", {256, inputs}}, {"fc1.bias", {256}},        {"fc2.weight", {256, 256}},
      {"fc2.bias", {256}},           {"fc3.weight", {256, 256}}, {"fc3.bias", {256}},
      {"fc4.weight", {2, 256}},      {"fc4.bias", {2}}};
  ASSERT_EQ(state.tensors.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(state.tensors[i].name, expected[i].first);
    EXPECT_EQ(state.tensors[i].array.shape, expected[i].second) << expected[i].first;
    EXPECT_EQ(state.tensors[i].array.dtype, DType::kFloat32);
  }
}

// Legacy storages are an int64 element count then the raw elements. Finds the
// one storage with `count` elements after `from`, by scanning raw bytes.
std::size_t FindStorage(const std::vector<std::uint8_t>& file, std::uint64_t count,
                        std::size_t from) {
  std::uint8_t pattern[8];
  for (int i = 0; i < 8; ++i) pattern[i] = static_cast<std::uint8_t>(count >> (8 * i));
  for (std::size_t i = from; i + 8 <= file.size(); ++i) {
    if (std::memcmp(file.data() + i, pattern, 8) == 0) return i + 8;
  }
  return 0;
}

float FloatAt(const std::vector<std::uint8_t>& file, std::size_t offset) {
  float value;
  std::memcpy(&value, file.data() + offset, 4);  // the test host is little-endian like the file
  return value;
}

TEST(TorchLegacyTest, DdpgLoadsWithKeysAndShapes) {
  const std::string path = testing::ReferencePath("ddpg.pt");
  SDDPG_REQUIRE_REFERENCE(path);
  auto state = ReadTorchStateDict(path);
  ASSERT_TRUE(state.ok()) << state.status().ToString();
  EXPECT_EQ(state->format, "torch-legacy");
  ExpectDdpgKeysAndShapes(*state, 22);

  // fc1.weight is the only storage of 256 x 22 = 5632 floats; the pickles
  // before the storages end well before byte 1000.
  auto raw = ReadFileBytes(path);
  ASSERT_TRUE(raw.ok());
  const std::size_t fc1 = FindStorage(*raw, 5632, 1000);
  ASSERT_NE(fc1, 0u);
  const NdArray& w = state->Find("fc1.weight")->array;
  for (const auto& [row, col] : {std::pair{0, 0}, {0, 21}, {3, 5}, {255, 21}}) {
    EXPECT_EQ(w.At(row * 22 + col), FloatAt(*raw, fc1 + 4 * (row * 22 + col)));
  }
}

TEST(TorchLegacyTest, DdpgPoissonHas24Inputs) {
  const std::string path = testing::ReferencePath("ddpg_poisson.pt");
  SDDPG_REQUIRE_REFERENCE(path);
  auto state = ReadTorchStateDict(path);
  ASSERT_TRUE(state.ok()) << state.status().ToString();
  ExpectDdpgKeysAndShapes(*state, 24);
}

TEST(TorchLegacyTest, DdpgBecomesAnAnnWithSigmoidOutput) {
  const std::string path = testing::ReferencePath("ddpg.pt");
  SDDPG_REQUIRE_REFERENCE(path);
  auto model = LoadActorCheckpoint({path});
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const auto* ann = std::get_if<ir::AnnModel>(&*model);
  ASSERT_NE(ann, nullptr);
  EXPECT_EQ(ann->ShapeString(), "22-256-256-256-2");
  EXPECT_EQ(ann->layers[0].activation, ir::Activation::kRelu);
  EXPECT_EQ(ann->layers[2].activation, ir::Activation::kRelu);
  EXPECT_EQ(ann->layers[3].activation, ir::Activation::kSigmoid);
  EXPECT_EQ(*DetectFileFormat(path), FileFormat::kTorchLegacy);
}

// Every proper prefix of the legacy file is refused with an error naming the
// file (never kInternal, our bug), and byte flips in its pickled header give
// either such an error or a state dict whose tensors are whole: each holds
// exactly shape-product x 4 bytes (an accepted header corruption can rename a
// key or change a value, never hand out a tensor shorter than its shape).
TEST(TorchLegacyTest, TruncationAndCorruptionGiveAnErrorOrWholeTensors) {
  const std::string path = testing::ReferencePath("ddpg.pt");
  SDDPG_REQUIRE_REFERENCE(path);
  auto raw = ReadFileBytes(path);
  ASSERT_TRUE(raw.ok());
  auto expect_input_error = [](const Status& status, const std::string& name) {
    EXPECT_NE(status.code(), StatusCode::kInternal) << status.ToString();
    EXPECT_NE(status.message().find(name + ": "), std::string::npos) << status.ToString();
  };
  for (std::size_t length :
       {0ul, 10ul, 15ul, 20ul, 100ul, 500ul, 1119ul, 1130ul, 1258ul, 30000ul, raw->size() - 1}) {
    auto state = ParseTorchStateDict(std::span(raw->data(), length), "cut.pt");
    ASSERT_FALSE(state.ok()) << "length " << length;
    expect_input_error(state.status(), "cut.pt");
  }
  std::uint32_t rng = 12345;
  int accepted = 0;
  int refused = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<std::uint8_t> copy = *raw;
    rng = rng * 1664525u + 1013904223u;
    copy[15 + rng % 1200] ^= static_cast<std::uint8_t>(1 + (rng >> 24) % 255);
    auto state = ParseTorchStateDict(copy, "flipped.pt");
    if (!state.ok()) {
      ++refused;
      expect_input_error(state.status(), "flipped.pt");
      continue;
    }
    ++accepted;
    EXPECT_FALSE(state->tensors.empty()) << "trial " << trial;
    for (const auto& tensor : state->tensors) {
      const std::int64_t elements = tensor.array.NumElements();
      ASSERT_GE(elements, 0) << "trial " << trial << ": " << tensor.name;
      EXPECT_EQ(tensor.array.data.size(),
                static_cast<std::size_t>(elements) * DTypeSize(tensor.array.dtype))
          << "trial " << trial << ": " << tensor.name;
    }
  }
  RecordProperty("accepted", accepted);
  RecordProperty("refused", refused);
  // The header is mostly structure (opcodes, lengths, storage keys): most
  // flips there must be caught.
  EXPECT_GT(refused, 100);
}

// --- zip format (PyTorch >= 1.6): the fixture is built here with libzip ---

// Emits a protocol-2 state_dict pickle with torch's persistent-id storages.
class StateDictPickle {
 public:
  StateDictPickle() {
    Raw({0x80, 0x02});
    Text("ccollections\nOrderedDict\n)R(");
  }
  void AddTensor(const std::string& name, const std::string& storage_key, int storage_numel,
                 int offset, const std::vector<int>& shape, const std::vector<int>& stride) {
    Unicode(name);
    Text("ctorch._utils\n_rebuild_tensor_v2\n((");
    Unicode("storage");
    Text("ctorch\nFloatStorage\n");
    Unicode(storage_key);
    Unicode("cpu");
    Int(storage_numel);
    Text("tQ");  // TUPLE (the persistent id), BINPERSID
    Int(offset);
    Text("(");
    for (int d : shape) Int(d);
    Text("t(");
    for (int s : stride) Int(s);
    Text("t");
    Raw({0x89});  // requires_grad False
    Text("ccollections\nOrderedDict\n)R");
    Text("tR");
  }
  std::vector<std::uint8_t> Finish() {
    Text("u.");
    return bytes_;
  }

 private:
  void Raw(std::initializer_list<int> bytes) {
    for (int b : bytes) bytes_.push_back(static_cast<std::uint8_t>(b));
  }
  void Text(const std::string& s) { bytes_.insert(bytes_.end(), s.begin(), s.end()); }
  void Int(int v) {
    Raw({'J'});
    for (int i = 0; i < 4; ++i) bytes_.push_back((static_cast<std::uint32_t>(v) >> (8 * i)) & 0xff);
  }
  void Unicode(const std::string& s) {
    Raw({'X'});
    for (int i = 0; i < 4; ++i) bytes_.push_back((s.size() >> (8 * i)) & 0xff);
    Text(s);
  }
  std::vector<std::uint8_t> bytes_;
};

std::vector<std::uint8_t> FloatBytes(const std::vector<float>& values) {
  std::vector<std::uint8_t> out(values.size() * 4);
  std::memcpy(out.data(), values.data(), out.size());
  return out;
}

// Writes a zip archive of (name, bytes) members to `path` with libzip.
void WriteZip(const std::string& path,
              const std::vector<std::pair<std::string, std::vector<std::uint8_t>>>& members) {
  int error = 0;
  zip_t* archive = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &error);
  ASSERT_NE(archive, nullptr);
  for (const auto& [name, bytes] : members) {
    zip_source_t* source = zip_source_buffer(archive, bytes.data(), bytes.size(), 0);
    ASSERT_NE(source, nullptr);
    ASSERT_GE(zip_file_add(archive, name.c_str(), source, ZIP_FL_OVERWRITE), 0);
  }
  ASSERT_EQ(zip_close(archive), 0);
}

class TorchZipTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // fc1.weight (2 x 3) is stored transposed: storage "0" holds the 3 x 2
    // matrix [[1, 4], [2, 5], [3, 6]] row-major, and the tensor views it with
    // stride (1, 2), so fc1.weight = [[1, 2, 3], [4, 5, 6]].
    // fc1.bias shares storage "1" at offset 1: storage [9, 0.5, -0.5] -> [0.5, -0.5].
    // fc2.weight (1 x 2) = [[7, 8]], fc2.bias = [0.25].
    StateDictPickle pickle;
    pickle.AddTensor("fc1.weight", "0", 6, 0, {2, 3}, {1, 2});
    pickle.AddTensor("fc1.bias", "1", 3, 1, {2}, {1});
    pickle.AddTensor("fc2.weight", "2", 2, 0, {1, 2}, {2, 1});
    pickle.AddTensor("fc2.bias", "3", 1, 0, {1}, {1});
    members_ = {{"archive/data.pkl", pickle.Finish()},
                {"archive/byteorder", {'l', 'i', 't', 't', 'l', 'e'}},
                {"archive/data/0", FloatBytes({1, 4, 2, 5, 3, 6})},
                {"archive/data/1", FloatBytes({9, 0.5f, -0.5f})},
                {"archive/data/2", FloatBytes({7, 8})},
                {"archive/data/3", FloatBytes({0.25f})},
                {"archive/version", {'3', '\n'}}};
    path_ = testing::TestTempDir() + "/tiny.pt";
  }
  std::vector<std::pair<std::string, std::vector<std::uint8_t>>> members_;
  std::string path_;
};

TEST_F(TorchZipTest, LoadsStridedAndOffsetViews) {
  WriteZip(path_, members_);
  auto state = ReadTorchStateDict(path_);
  ASSERT_TRUE(state.ok()) << state.status().ToString();
  EXPECT_EQ(state->format, "torch-zip");
  const NdArray& w = state->Find("fc1.weight")->array;
  EXPECT_EQ(w.shape, (std::vector<std::int64_t>{2, 3}));
  const float expected_w[] = {1, 2, 3, 4, 5, 6};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(w.At(i), expected_w[i]) << i;
  const NdArray& b = state->Find("fc1.bias")->array;
  EXPECT_EQ(b.At(0), 0.5);
  EXPECT_EQ(b.At(1), -0.5);

  auto san = StateDictToSanModel(*state, path_, 5);
  ASSERT_TRUE(san.ok()) << san.status().ToString();
  EXPECT_EQ(san->ShapeString(), "3-2-1");
  EXPECT_EQ(san->layers[1].dense.Weight(0, 1), 8.0f);
  EXPECT_EQ(san->provenance.format, "torch-zip");
  EXPECT_EQ(*DetectFileFormat(path_), FileFormat::kTorchZip);
}

TEST_F(TorchZipTest, BigEndianStoragesAreSwapped) {
  members_[1].second = {'b', 'i', 'g'};
  for (std::size_t m = 2; m <= 5; ++m) {
    auto& bytes = members_[m].second;
    for (std::size_t i = 0; i < bytes.size(); i += 4)
      std::reverse(bytes.begin() + i, bytes.begin() + i + 4);
  }
  WriteZip(path_, members_);
  auto state = ReadTorchStateDict(path_);
  ASSERT_TRUE(state.ok()) << state.status().ToString();
  EXPECT_EQ(state->Find("fc2.weight")->array.At(1), 8.0);
}

TEST_F(TorchZipTest, ShortStorageIsDataLoss) {
  members_[2].second = FloatBytes({1, 4, 2, 5, 3});  // 5 of the 6 declared elements
  WriteZip(path_, members_);
  auto state = ReadTorchStateDict(path_);
  EXPECT_EQ(state.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(state.status().message().find("archive/data/0"), std::string::npos)
      << state.status().message();
}

TEST_F(TorchZipTest, ViewOutsideItsStorageIsRefused) {
  StateDictPickle pickle;
  pickle.AddTensor("fc1.weight", "0", 6, 1, {2, 3}, {3, 1});  // reaches element 6 of 0..5
  pickle.AddTensor("fc1.bias", "1", 3, 0, {2}, {1});
  members_[0].second = pickle.Finish();
  WriteZip(path_, members_);
  auto state = ReadTorchStateDict(path_);
  EXPECT_EQ(state.status().code(), StatusCode::kDataLoss);
  // Caught while unpickling (against the storage size the persistent id
  // declares), before any data is read.
  EXPECT_NE(state.status().message().find("storage '0'"), std::string::npos)
      << state.status().message();
}

TEST_F(TorchZipTest, MissingMemberIsNamed) {
  members_.erase(members_.begin() + 5);  // archive/data/3
  WriteZip(path_, members_);
  auto state = ReadTorchStateDict(path_);
  EXPECT_EQ(state.status().code(), StatusCode::kNotFound);
  EXPECT_NE(state.status().message().find("archive/data/3"), std::string::npos);
}

TEST_F(TorchZipTest, ZipWithoutPickleIsNotACheckpoint) {
  WriteZip(path_, {{"notes.txt", {'h', 'i'}}});
  auto state = ReadTorchStateDict(path_);
  EXPECT_EQ(state.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(state.status().message().find("data.pkl"), std::string::npos);
}

TEST_F(TorchZipTest, UnexpectedKeyIsNamed) {
  StateDictPickle pickle;
  pickle.AddTensor("conv1.weight", "0", 6, 0, {2, 3}, {3, 1});
  members_[0].second = pickle.Finish();
  WriteZip(path_, members_);
  auto state = ReadTorchStateDict(path_);
  ASSERT_TRUE(state.ok()) << state.status().ToString();
  auto ann = StateDictToAnnModel(*state, "tiny.pt");
  EXPECT_EQ(ann.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(ann.status().message().find("conv1.weight"), std::string::npos);
}

TEST_F(TorchZipTest, TruncatedArchiveNeverCrashes) {
  WriteZip(path_, members_);
  auto raw = ReadFileBytes(path_);
  ASSERT_TRUE(raw.ok());
  for (std::size_t length = 0; length < raw->size(); length += 7) {
    auto state = ParseTorchStateDict(std::span(raw->data(), length), "cut.pt");
    EXPECT_FALSE(state.ok()) << "length " << length;
  }
}

TEST(TorchFormatTest, GarbageIsNotACheckpoint) {
  const std::vector<std::uint8_t> garbage = {'h', 'e', 'l', 'l', 'o'};
  auto state = ParseTorchStateDict(garbage, "x.pt");
  EXPECT_EQ(state.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(state.status().message().find("x.pt: not a PyTorch checkpoint"), std::string::npos);
}

}  // namespace
}  // namespace sddpg::formats
