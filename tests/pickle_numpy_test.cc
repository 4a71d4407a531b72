// Tests of the restricted pickle reader: numpy arrays and dtypes, as numpy's
// __reduce__ pickles them at protocols 2, 3 and 4 (fixtures in
// pickle_test_util.h).
#include "sddpg/formats/pickle.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "pickle_test_util.h"

namespace sddpg::formats {
namespace {

using namespace std::literals;
using namespace pickle_test_util;

void ExpectNumpyThreeFloats(const PyRef& v) {
  const NdArray* a = v->AsNdArray();
  ASSERT_NE(a, nullptr) << v->KindName();
  EXPECT_EQ(a->dtype, DType::kFloat32);
  EXPECT_EQ(a->shape, std::vector<std::int64_t>({3}));
  EXPECT_EQ(Floats(*a), std::vector<float>({1.0f, 2.0f, -0.5f}));
}

TEST(PickleNumpy, Protocol3) { ExpectNumpyThreeFloats(ParseOk(kNumpyP3)); }
TEST(PickleNumpy, Protocol2WithCodecsEncode) { ExpectNumpyThreeFloats(ParseOk(kNumpyP2)); }
TEST(PickleNumpy, Protocol4WithFramesAndStackGlobal) { ExpectNumpyThreeFloats(ParseOk(kNumpyP4)); }

TEST(PickleNumpy, HelperBuildsTheSameProtocol3Pickle) {
  // Guards the helper the other numpy tests use.
  const std::string s = NumpyP3("K\x03\x85"sv, "f4", "<", false,
                                "C\x0c\x00\x00\x80\x3f\x00\x00\x00\x40\x00\x00\x00\xbf"sv);
  ExpectNumpyThreeFloats(ParseOk(s));
}

TEST(PickleNumpy, BigEndianFloat64IsSwapped) {
  // [1.5, -2.0] as '>f8': 1.5 = 3f f8 00.., -2.0 = c0 00 00..
  const std::string s = NumpyP3("K\x02\x85"sv, "f8", ">", false,
                                "C\x10"
                                "\x3f\xf8\x00\x00\x00\x00\x00\x00"
                                "\xc0\x00\x00\x00\x00\x00\x00\x00"sv);
  PyRef v = ParseOk(s);
  const NdArray* a = v->AsNdArray();
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->dtype, DType::kFloat64);
  EXPECT_EQ(a->ShapeString(), "(2,)");
  EXPECT_EQ(a->At(0), 1.5);
  EXPECT_EQ(a->At(1), -2.0);
}

TEST(PickleNumpy, BigEndianFromTheDTypeName) {
  // dtype('>i4') with state byte order '>' (numpy writes both).
  const std::string s = NumpyP3("K\x01\x85"sv, ">i4", ">", false, "C\x04\x00\x00\x01\x02"sv);
  PyRef v = ParseOk(s);
  ASSERT_NE(v->AsNdArray(), nullptr);
  EXPECT_EQ(v->AsNdArray()->At(0), 0x0102);
}

TEST(PickleNumpy, FortranOrderIsConvertedToCOrder) {
  // The 2x3 matrix [[1, 2, 3], [4, 5, 6]] in column-major order is
  // 1 4 2 5 3 6; in C order it must read 1 2 3 4 5 6.
  const std::string s = NumpyP3("K\x02K\x03\x86"sv, "i4", "<", true,
                                "C\x18"
                                "\x01\x00\x00\x00"
                                "\x04\x00\x00\x00"
                                "\x02\x00\x00\x00"
                                "\x05\x00\x00\x00"
                                "\x03\x00\x00\x00"
                                "\x06\x00\x00\x00"sv);
  PyRef v = ParseOk(s);
  const NdArray* a = v->AsNdArray();
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->ShapeString(), "(2, 3)");
  for (int i = 0; i < 6; ++i) EXPECT_EQ(a->At(i), i + 1) << i;
}

TEST(PickleNumpy, Fortran3DBigEndian) {
  // Shape (2, 1, 2), '>i8', Fortran: element (i, 0, k) sits at i + 2k, so the
  // column-major values 10 20 30 40 are (0,0,0)=10 (1,0,0)=20 (0,0,1)=30
  // (1,0,1)=40 and C order reads 10 30 20 40.
  const std::string s = NumpyP3("K\x02K\x01K\x02\x87"sv, "i8", ">", true,
                                "C\x20"
                                "\x00\x00\x00\x00\x00\x00\x00\x0a"
                                "\x00\x00\x00\x00\x00\x00\x00\x14"
                                "\x00\x00\x00\x00\x00\x00\x00\x1e"
                                "\x00\x00\x00\x00\x00\x00\x00\x28"sv);
  PyRef v = ParseOk(s);
  const NdArray* a = v->AsNdArray();
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->dtype, DType::kInt64);
  EXPECT_EQ(a->At(0), 10);
  EXPECT_EQ(a->At(1), 30);
  EXPECT_EQ(a->At(2), 20);
  EXPECT_EQ(a->At(3), 40);
}

TEST(PickleNumpy, Python2StyleStrRawdataIsLatin1) {
  // rawdata as SHORT_BINSTRING (a Python 2 str): bytes 00 00 80 3f = 1.0f.
  const std::string s = NumpyP3("K\x01\x85"sv, "f4", "|", false, "U\x04\x00\x00\x80\x3f"sv);
  PyRef v = ParseOk(s);
  ASSERT_NE(v->AsNdArray(), nullptr);
  EXPECT_EQ(v->AsNdArray()->At(0), 1.0);
}

TEST(PickleNumpy, EmptyArray) {
  const std::string s = NumpyP3("K\x00K\x04\x86"sv, "f8", "<", false, "C\x00"sv);
  PyRef v = ParseOk(s);
  ASSERT_NE(v->AsNdArray(), nullptr);
  EXPECT_EQ(v->AsNdArray()->NumElements(), 0);
  EXPECT_EQ(v->AsNdArray()->ShapeString(), "(0, 4)");
}

TEST(PickleNumpy, RawdataLengthMismatchIsDataLoss) {
  const std::string s =
      NumpyP3("K\x03\x85"sv, "f4", "<", false, "C\x08\x00\x00\x80\x3f\x00\x00\x00\x40"sv);
  EXPECT_STATUS(Parse(s), StatusCode::kDataLoss,
                "ndarray of shape (3,) and dtype f4 needs 3 x 4 = 12 bytes of data, but the "
                "pickle holds 8");
}

TEST(PickleNumpy, NegativeDimensionIsDataLoss) {
  // shape (-1,) via BININT -1
  const std::string s = NumpyP3("J\xff\xff\xff\xff\x85"sv, "f4", "<", false, "C\x00"sv);
  EXPECT_STATUS(Parse(s), StatusCode::kDataLoss, "negative value -1");
}

TEST(PickleNumpy, ShapeProductOverflowIsDataLoss) {
  // shape (2^31 - 1, 2^31 - 1, 2^31 - 1): the product overflows int64.
  const std::string s = NumpyP3("J\xff\xff\xff\x7fJ\xff\xff\xff\x7fJ\xff\xff\xff\x7f\x87"sv, "f4",
                                "<", false, "C\x00"sv);
  EXPECT_STATUS(Parse(s), StatusCode::kDataLoss, "overflows int64");
}

TEST(PickleNumpy, ObjectArraysAndOtherDTypesAreUnimplemented) {
  EXPECT_STATUS(Parse(NumpyP3("K\x01\x85"sv, "O8", "|", false, "]"sv)), StatusCode::kUnimplemented,
                "numpy dtype 'O8' is not supported");
  EXPECT_STATUS(Parse(NumpyP3("K\x01\x85"sv, "f4", "<", false, "]"sv)), StatusCode::kUnimplemented,
                "object arrays");
}

TEST(PickleNumpy, UnfilledArrayIsDataLoss) {
  // _reconstruct(ndarray, (0,), b'b') with no BUILD.
  constexpr auto s =
      "\x80\x03"
      "cnumpy.core.multiarray\n_reconstruct\n"
      "cnumpy\nndarray\n"
      "K\x00\x85"
      "C\x01"
      "b"
      "\x87"
      "R"
      "."sv;
  EXPECT_STATUS(Parse(s), StatusCode::kDataLoss, "never filled by BUILD");
}

}  // namespace
}  // namespace sddpg::formats
