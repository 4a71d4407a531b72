// Tests of the restricted pickle reader and NdArray.
//
// Every fixture is a byte string assembled by hand, one opcode a line, in
// the notation of `python3 -m pickletools`. The numpy ones were checked
// against what CPython's pickler emits for numpy's __reduce__ output
// (ndarray -> _reconstruct(ndarray, (0,), b'b') + BUILD state, dtype ->
// dtype('f4', False, True) + BUILD (3, '<', None, None, None, -1, -1, 0)).
// Note: "\x00" "b" is split because a C++ \x escape swallows every hex digit
// that follows it.
#include "sddpg/formats/pickle.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/base/file_util.h"
#include "test_util.h"

namespace sddpg::formats {
namespace {

using namespace std::literals;

std::span<const std::uint8_t> Span(std::string_view s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

StatusOr<PickleResult> Parse(std::string_view s, const PickleLimits& limits = {}) {
  return ParsePickle(Span(s), limits);
}

PyRef ParseOk(std::string_view s) {
  auto r = Parse(s);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (!r.ok()) return std::make_shared<PyObject>();
  EXPECT_EQ(r->bytes_consumed, s.size());
  return r->value;
}

#define EXPECT_STATUS(expr, expected_code, substring)                                    \
  do {                                                                                   \
    const ::sddpg::Status st_ = (expr).status();                                         \
    EXPECT_EQ(st_.code(), expected_code) << st_.ToString();                              \
    EXPECT_NE(st_.message().find(substring), std::string::npos)                          \
        << "message was: " << st_.message() << "\nexpected to contain: " << (substring); \
  } while (false)

std::vector<float> Floats(const NdArray& a) {
  std::vector<float> v(a.data.size() / 4);
  std::memcpy(v.data(), a.data.data(), v.size() * 4);
  return v;
}

// ---------------------------------------------------------------------------
// numpy arrays: the float32 array [1.0, 2.0, -0.5], shape (3,).
// Little-endian f4: 1.0 = 00 00 80 3f, 2.0 = 00 00 00 40, -0.5 = 00 00 00 bf.

// Protocol 3, as numpy.ndarray.__reduce__ pickles from Python 3.
constexpr std::string_view kNumpyP3 =
    "\x80\x03"                                // PROTO 3
    "cnumpy.core.multiarray\n_reconstruct\n"  // GLOBAL
    "q\x00"                                   // BINPUT 0
    "cnumpy\nndarray\n"                       // GLOBAL
    "q\x01"                                   // BINPUT 1
    "K\x00"                                   // BININT1 0
    "\x85"                                    // TUPLE1 -> (0,)
    "q\x02"                                   // BINPUT 2
    "C\x01"
    "b"                // SHORT_BINBYTES b'b'
    "q\x03"            // BINPUT 3
    "\x87"             // TUPLE3
    "q\x04"            // BINPUT 4
    "R"                // REDUCE -> empty array
    "q\x05"            // BINPUT 5
    "("                // MARK (array state)
    "K\x01"            //   BININT1 1 (version)
    "K\x03"            //   BININT1 3
    "\x85"             //   TUPLE1 -> shape (3,)
    "q\x06"            //   BINPUT 6
    "cnumpy\ndtype\n"  //   GLOBAL
    "q\x07"            //   BINPUT 7
    "X\x02\x00\x00\x00"
    "f4"     //   BINUNICODE 'f4'
    "q\x08"  //   BINPUT 8
    "\x89"   //   NEWFALSE
    "\x88"   //   NEWTRUE
    "\x87"   //   TUPLE3
    "q\x09"  //   BINPUT 9
    "R"      //   REDUCE -> dtype
    "q\x0a"  //   BINPUT 10
    "("      //   MARK (dtype state)
    "K\x03"  //     BININT1 3
    "X\x01\x00\x00\x00"
    "<"                  //     BINUNICODE '<'
    "q\x0b"              //     BINPUT 11
    "NNN"                //     NONE NONE NONE
    "J\xff\xff\xff\xff"  //     BININT -1
    "J\xff\xff\xff\xff"  //     BININT -1
    "K\x00"              //     BININT1 0
    "t"                  //     TUPLE
    "q\x0c"              //   BINPUT 12
    "b"                  //   BUILD (dtype)
    "\x89"               //   NEWFALSE (is_fortran)
    "C\x0c"
    "\x00\x00\x80\x3f"
    "\x00\x00\x00\x40"
    "\x00\x00\x00\xbf"  // SHORT_BINBYTES
    "q\x0d"             //   BINPUT 13
    "t"                 //   TUPLE
    "q\x0e"             // BINPUT 14
    "b"                 // BUILD (array)
    "."sv;              // STOP

// Protocol 2 from Python 3: bytes become _codecs.encode(str, 'latin1'); the
// rawdata str holds U+0080 and U+00BF, which are C2 80 and C2 BF in UTF-8.
constexpr std::string_view kNumpyP2 =
    "\x80\x02"                                // PROTO 2
    "cnumpy.core.multiarray\n_reconstruct\n"  // GLOBAL
    "q\x00"                                   // BINPUT 0
    "cnumpy\nndarray\n"                       // GLOBAL
    "q\x01"                                   // BINPUT 1
    "K\x00"
    "\x85"
    "q\x02"               // (0,)
    "c_codecs\nencode\n"  // GLOBAL
    "q\x03"               // BINPUT 3
    "X\x01\x00\x00\x00"
    "b"
    "q\x04"  // BINUNICODE 'b'
    "X\x06\x00\x00\x00"
    "latin1"
    "q\x05"  // BINUNICODE 'latin1'
    "\x86"
    "q\x06"  // TUPLE2
    "R"
    "q\x07"  // REDUCE -> b'b'
    "\x87"
    "q\x08"  // TUPLE3
    "R"
    "q\x09"  // REDUCE -> empty array
    "("      // MARK
    "K\x01"  //   version 1
    "K\x03"
    "\x85"
    "q\x0a"  //   shape (3,)
    "cnumpy\ndtype\n"
    "q\x0b"  //   GLOBAL
    "X\x02\x00\x00\x00"
    "f4"
    "q\x0c"  //   'f4'
    "\x89\x88\x87"
    "q\x0d"  //   False, True, TUPLE3
    "R"
    "q\x0e"  //   REDUCE -> dtype
    "("      //   MARK
    "K\x03"
    "X\x01\x00\x00\x00"
    "<"
    "q\x0f"  //     3, '<'
    "NNN"
    "J\xff\xff\xff\xff"
    "J\xff\xff\xff\xff"
    "K\x00"  //  None x3, -1, -1, 0
    "t"
    "q\x10"              //     TUPLE
    "b"                  //   BUILD (dtype)
    "\x89"               //   NEWFALSE
    "h\x03"              //   BINGET 3 (_codecs.encode)
    "X\x0e\x00\x00\x00"  //   BINUNICODE, 14 UTF-8 bytes:
    "\x00\x00\xc2\x80\x3f"
    "\x00\x00\x00\x40"
    "\x00\x00\x00\xc2\xbf"
    "q\x11"  //   BINPUT 17
    "h\x05"  //   BINGET 5 ('latin1')
    "\x86"
    "q\x12"  //   TUPLE2
    "R"
    "q\x13"  //   REDUCE -> 12 bytes
    "t"
    "q\x14"  //   TUPLE
    "b"      // BUILD (array)
    "."sv;   // STOP

// Protocol 4: FRAME, SHORT_BINUNICODE, STACK_GLOBAL, MEMOIZE.
constexpr std::string_view kNumpyP4 =
    "\x80\x04"                              // PROTO 4
    "\x95\x94\x00\x00\x00\x00\x00\x00\x00"  // FRAME 148
    "\x8c\x15"
    "numpy.core.multiarray"
    "\x94"  // SHORT_BINUNICODE, MEMOIZE 0
    "\x8c\x0c"
    "_reconstruct"
    "\x94"      // SHORT_BINUNICODE, MEMOIZE 1
    "\x93\x94"  // STACK_GLOBAL, MEMOIZE 2
    "\x8c\x05"
    "numpy"
    "\x94"  // MEMOIZE 3
    "\x8c\x07"
    "ndarray"
    "\x94"      // MEMOIZE 4
    "\x93\x94"  // STACK_GLOBAL, MEMOIZE 5
    "K\x00"
    "\x85\x94"  // (0,), MEMOIZE 6
    "C\x01"
    "b"
    "\x94"      // b'b', MEMOIZE 7
    "\x87\x94"  // TUPLE3, MEMOIZE 8
    "R\x94"     // REDUCE, MEMOIZE 9
    "("         // MARK
    "K\x01"     //   version 1
    "K\x03"
    "\x85\x94"  //   (3,), MEMOIZE 10
    "h\x03"     //   BINGET 3 ('numpy')
    "\x8c\x05"
    "dtype"
    "\x94"      //   MEMOIZE 11
    "\x93\x94"  //   STACK_GLOBAL, MEMOIZE 12
    "\x8c\x02"
    "f4"
    "\x94"              //   MEMOIZE 13
    "\x89\x88\x87\x94"  //   False, True, TUPLE3, MEMOIZE 14
    "R\x94"             //   REDUCE, MEMOIZE 15
    "("                 //   MARK
    "K\x03"
    "\x8c\x01"
    "<"
    "\x94"  //     3, '<', MEMOIZE 16
    "NNN"
    "J\xff\xff\xff\xff"
    "J\xff\xff\xff\xff"
    "K\x00"
    "t\x94"  //     TUPLE, MEMOIZE 17
    "b"      //   BUILD (dtype)
    "\x89"   //   NEWFALSE
    "C\x0c"
    "\x00\x00\x80\x3f"
    "\x00\x00\x00\x40"
    "\x00\x00\x00\xbf"
    "\x94"
    "t\x94"  //   TUPLE, MEMOIZE 19
    "b"      // BUILD (array)
    "."sv;   // STOP

// The same header for any protocol-3 array; shape/dtype/order/raw vary.
std::string NumpyP3(std::string_view shape_ops, std::string_view dtype_name, std::string_view order,
                    bool fortran, std::string_view rawdata_op) {
  std::string s;
  s += "\x80\x03"sv;
  s += "cnumpy.core.multiarray\n_reconstruct\n"
       "cnumpy\nndarray\n"
       "K\x00\x85"  // (0,)
       "C\x01"
       "b"          // b'b'
       "\x87R"      // TUPLE3 REDUCE
       "(K\x01"sv;  // MARK, version 1
  s += shape_ops;
  s += "cnumpy\ndtype\n"sv;
  s += "X"sv;
  s += static_cast<char>(dtype_name.size());
  s += "\x00\x00\x00"sv;
  s += dtype_name;
  s += "\x89\x88\x87R"  // False True TUPLE3 REDUCE
       "(K\x03X\x01\x00\x00\x00"sv;
  s += order;
  s += "NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb"sv;  // ... TUPLE BUILD
  s += fortran ? "\x88"sv : "\x89"sv;
  s += rawdata_op;
  s += "tb."sv;  // TUPLE BUILD STOP
  return s;
}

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

// ---------------------------------------------------------------------------
// OrderedDict and torch.

TEST(PickleCollections, OrderedDictKeepsInsertionOrder) {
  // OrderedDict([('b', 1), ('a', 2)]) at protocol 2.
  constexpr auto s =
      "\x80\x02"  // PROTO 2
      "ccollections\nOrderedDict\n"
      "q\x00"  // GLOBAL, BINPUT 0
      ")"
      "R"
      "q\x01"  // EMPTY_TUPLE REDUCE BINPUT 1
      "("      // MARK
      "X\x01\x00\x00\x00"
      "b"
      "q\x02"
      "K\x01"  //   'b' 1
      "X\x01\x00\x00\x00"
      "a"
      "q\x03"
      "K\x02"  //   'a' 2
      "u"      // SETITEMS
      "."sv;   // STOP
  PyRef v = ParseOk(s);
  const PyDict* d = v->AsDict();
  ASSERT_NE(d, nullptr);
  ASSERT_EQ(d->items.size(), 2u);
  EXPECT_EQ(*d->items[0].first->AsString(), "b");
  EXPECT_EQ(*d->items[0].second->AsInt(), 1);
  EXPECT_EQ(*d->items[1].first->AsString(), "a");
  EXPECT_EQ(*d->items[1].second->AsInt(), 2);
}

// A torch state_dict fragment in the style of the legacy .pt file:
// OrderedDict({'fc.weight': Parameter(_rebuild_tensor_v2(...)), 'fc.bias': ...})
// plus the `_metadata` BUILD.
constexpr std::string_view kTorchStateDict =
    "\x80\x02"  // PROTO 2
    "ccollections\nOrderedDict\n"
    "q\x00"  // GLOBAL, BINPUT 0
    ")R"
    "q\x01"  // OrderedDict()
    "("      // MARK
    "X\x09\x00\x00\x00"
    "fc.weight"  //   key
    "ctorch._utils\n_rebuild_tensor_v2\n"
    "q\x03"  //   GLOBAL, BINPUT 3
    "("      //   MARK (args)
    "("      //     MARK (pid)
    "X\x07\x00\x00\x00"
    "storage"  //       'storage'
    "ctorch\nFloatStorage\n"
    "q\x05"  //       GLOBAL, BINPUT 5
    "X\x02\x00\x00\x00"
    "17"  //       key '17'
    "X\x03\x00\x00\x00"
    "cpu"             //       location
    "K\x0c"           //       numel 12
    "N"               //       view_metadata None
    "t"               //     TUPLE
    "Q"               //     BINPERSID
    "K\x02"           //     storage_offset 2
    "K\x02K\x03\x86"  //     size (2, 3)
    "K\x03K\x01\x86"  //     stride (3, 1)
    "\x89"            //     requires_grad False
    "h\x00)R"         //     OrderedDict() hooks
    "t"               //   TUPLE
    "R"               //   REDUCE -> tensor
    "X\x07\x00\x00\x00"
    "fc.bias"                              //   key
    "ctorch._utils\n_rebuild_parameter\n"  //   GLOBAL
    "h\x03"                                //   BINGET 3 (_rebuild_tensor_v2)
    "("                                    //   MARK
    "(X\x07\x00\x00\x00"
    "storage"                  //     pid: 'storage'
    "ctorch\nDoubleStorage\n"  //       DoubleStorage
    "X\x01\x00\x00\x00"
    "9"
    "X\x06\x00\x00\x00"
    "cuda:0"
    "K\x03"
    "t"  // '9' 'cuda:0' 3
    "Q"  //     BINPERSID
    "K\x00"
    "K\x03\x85"
    "K\x01\x85"
    "\x89"
    "h\x00)R"  //    0, (3,), (1,), False, hooks
    "h\x00)R"  //     metadata: OrderedDict()
    "t"
    "R"  //   TUPLE REDUCE -> tensor
    "\x88"
    "h\x00)R"
    "\x87"
    "R"  //   (tensor, True, hooks) REDUCE
    "u"  // SETITEMS
    "}"
    "X\x09\x00\x00\x00"
    "_metadata"  // state {'_metadata':
    "h\x00)R"
    "s"     //         OrderedDict()} SETITEM
    "b"     // BUILD (ignored)
    "."sv;  // STOP

TEST(PickleTorch, RebuildTensorV2WithPersistentId) {
  PyRef v = ParseOk(kTorchStateDict);
  const PyDict* d = v->AsDict();
  ASSERT_NE(d, nullptr);
  ASSERT_EQ(d->items.size(), 2u);
  EXPECT_EQ(*d->items[0].first->AsString(), "fc.weight");
  const TorchTensorRef* w = d->items[0].second->AsTorchTensor();
  ASSERT_NE(w, nullptr) << d->items[0].second->KindName();
  EXPECT_EQ(w->dtype, DType::kFloat32);
  EXPECT_EQ(w->storage_key, "17");
  EXPECT_EQ(w->storage_numel, 12);
  EXPECT_EQ(w->storage_offset, 2);
  EXPECT_EQ(w->shape, std::vector<std::int64_t>({2, 3}));
  EXPECT_EQ(w->stride, std::vector<std::int64_t>({3, 1}));
  const TorchTensorRef* b = d->items[1].second->AsTorchTensor();
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->dtype, DType::kFloat64);
  EXPECT_EQ(b->storage_key, "9");
  EXPECT_EQ(b->storage_numel, 3);
  EXPECT_EQ(b->shape, std::vector<std::int64_t>({3}));
}

std::string TorchTensorPickle(std::string_view pid_fields, std::string_view offset_size_stride) {
  std::string s(
      "\x80\x02"
      "ctorch._utils\n_rebuild_tensor\n"
      "((X\x07\x00\x00\x00storage"
      "ctorch\nFloatStorage\n"sv);
  s += pid_fields;
  s += "tQ"sv;
  s += offset_size_stride;
  s += "tR."sv;
  return s;
}

TEST(PickleTorch, RebuildTensorV1AndBareStorage) {
  // _rebuild_tensor(storage('k', 'cpu', 6), 0, (6,), (1,))
  PyRef v =
      ParseOk(TorchTensorPickle("X\x01\x00\x00\x00kX\x03\x00\x00\x00"
                                "cpuK\x06"sv,
                                "K\x00K\x06\x85K\x01\x85"sv));
  ASSERT_NE(v->AsTorchTensor(), nullptr);
  EXPECT_EQ(v->AsTorchTensor()->shape, std::vector<std::int64_t>({6}));
  // A persistent id on its own is a 1-D view of the whole storage.
  constexpr auto bare =
      "\x80\x02(X\x07\x00\x00\x00storagectorch\nLongStorage\n"
      "X\x01\x00\x00\x00kX\x03\x00\x00\x00"
      "cpuK\x05tQ."sv;
  PyRef s = ParseOk(bare);
  ASSERT_NE(s->AsTorchTensor(), nullptr);
  EXPECT_EQ(s->AsTorchTensor()->dtype, DType::kInt64);
  EXPECT_EQ(s->AsTorchTensor()->shape, std::vector<std::int64_t>({5}));
}

TEST(PickleTorch, ViewPastTheStorageIsDataLoss) {
  // size (2, 3), stride (3, 1), offset 1 reaches element 1 + 3 + 2 = 6 of a
  // 6-element storage (valid indices 0..5).
  EXPECT_STATUS(Parse(TorchTensorPickle("X\x01\x00\x00\x00kX\x03\x00\x00\x00"
                                        "cpuK\x06"sv,
                                        "K\x01K\x02K\x03\x86K\x03K\x01\x86"sv)),
                StatusCode::kDataLoss, "reaches past the end of storage 'k' of 6 elements");
  // The same at offset 0 fits exactly.
  EXPECT_TRUE(Parse(TorchTensorPickle("X\x01\x00\x00\x00kX\x03\x00\x00\x00"
                                      "cpuK\x06"sv,
                                      "K\x00K\x02K\x03\x86K\x03K\x01\x86"sv))
                  .ok());
}

TEST(PickleTorch, BadPersistentIdsAreRefused) {
  // A plain string pid (protocol 0 PERSID).
  EXPECT_STATUS(Parse("Pfoo\n."sv), StatusCode::kDataLoss, "only torch storage ids");
  // A storage view (view_metadata not None).
  EXPECT_STATUS(Parse(TorchTensorPickle("X\x01\x00\x00\x00kX\x03\x00\x00\x00"
                                        "cpuK\x06"
                                        "K\x00"sv,
                                        "K\x00K\x06\x85K\x01\x85"sv)),
                StatusCode::kUnimplemented, "view of another storage");
  // _rebuild_tensor on a tuple instead of a storage.
  constexpr auto not_storage =
      "\x80\x02"
      "ctorch._utils\n_rebuild_tensor\n"
      "("
      ")"
      "K\x00"
      ")"
      ")"
      "t"
      "R."sv;
  EXPECT_FALSE(Parse(not_storage).ok());
}

TEST(PickleTorch, LegacyMagicNumberIsABigIntAndPicklesChain) {
  // The first two pickles of a legacy torch.save file.
  constexpr auto s =
      "\x80\x02"  // PROTO 2
      "\x8a\x0a"
      "\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19"  // LONG1 0x1950a86a20f9469cfc6c
      "."                                         // STOP
      "\x80\x02"
      "M\xe9\x03"
      "."sv;  // PROTO 2, BININT2 1001, STOP
  auto r = Parse(s);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->bytes_consumed, 15u);
  const PyBigInt* magic = r->value->AsBigInt();
  ASSERT_NE(magic, nullptr) << r->value->KindName();
  EXPECT_EQ(magic->le_bytes, std::vector<std::uint8_t>(
                                 {0x6c, 0xfc, 0x9c, 0x46, 0xf9, 0x20, 0x6a, 0xa8, 0x50, 0x19}));
  auto r2 = ParsePickle(Span(s).subspan(r->bytes_consumed));
  ASSERT_TRUE(r2.ok()) << r2.status().ToString();
  EXPECT_EQ(*r2->value->AsInt(), 1001);
  EXPECT_EQ(r2->bytes_consumed, 6u);
}

// ---------------------------------------------------------------------------
// Refusal.

TEST(PickleSecurity, MaliciousOsSystemIsRefusedAndNothingRuns) {
  const std::string marker = sddpg::testing::TestTempDir() + "/pwned";
  const std::string command = "touch " + marker;
  std::string s = "cos\nsystem\n";  // GLOBAL 'os system'
  s += 'X';                         // BINUNICODE command
  for (int i = 0; i < 4; ++i) s += static_cast<char>((command.size() >> (8 * i)) & 0xff);
  s += command;
  s += "\x85"
       "R.";  // TUPLE1 REDUCE STOP
  EXPECT_STATUS(Parse(s), StatusCode::kPermissionDenied,
                "refusing to load: pickle calls os.system");
  // The protocol 0 spelling: GLOBAL, MARK, STRING, TUPLE, REDUCE.
  const std::string p0 = "cos\nsystem\n(S'" + command + "'\ntR.";
  EXPECT_STATUS(Parse(p0), StatusCode::kPermissionDenied,
                "refusing to load: pickle calls os.system");
  EXPECT_FALSE(std::filesystem::exists(marker));
}

TEST(PickleSecurity, OtherGlobalsAreRefusedByName) {
  EXPECT_STATUS(Parse("cbuiltins\neval\n."sv), StatusCode::kPermissionDenied,
                "refusing to load: pickle calls builtins.eval");
  EXPECT_STATUS(Parse("c__builtin__\ngetattr\n."sv), StatusCode::kPermissionDenied,
                "refusing to load: pickle calls __builtin__.getattr");
  EXPECT_STATUS(Parse("cposix\nsystem\n."sv), StatusCode::kPermissionDenied,
                "refusing to load: pickle calls posix.system");
  // STACK_GLOBAL 'subprocess' 'Popen'
  EXPECT_STATUS(Parse("\x80\x04\x8c\x0asubprocess\x8c\x05Popen\x93."sv),
                StatusCode::kPermissionDenied, "refusing to load: pickle calls subprocess.Popen");
  // Storage types outside the allow-list.
  EXPECT_STATUS(Parse("ctorch\nHalfStorage\n."sv), StatusCode::kPermissionDenied,
                "pickle calls torch.HalfStorage");
  // INST and OBJ name the class even when it is allowed elsewhere.
  EXPECT_STATUS(Parse("(ios\nsystem\n."sv), StatusCode::kPermissionDenied,
                "refusing to load: pickle calls os.system through INST");
  EXPECT_STATUS(Parse("(ccollections\nOrderedDict\no."sv), StatusCode::kPermissionDenied,
                "pickle calls collections.OrderedDict through OBJ");
  // The copyreg extension registry.
  EXPECT_STATUS(Parse("\x80\x02\x82\x01."sv), StatusCode::kPermissionDenied, "EXT1 code 1");
  // Names with control bytes are escaped in the message.
  EXPECT_STATUS(Parse("cos\x01\nsystem\n."sv), StatusCode::kPermissionDenied, "os\\x01.system");
}

TEST(PickleSecurity, AllowedGlobalsCannotBeMisused) {
  // REDUCE on something that is not a global.
  EXPECT_STATUS(Parse("K\x01)R."sv), StatusCode::kDataLoss, "REDUCE at byte 3");
  // _codecs.encode to another encoding.
  EXPECT_STATUS(Parse("c_codecs\nencode\nX\x01\x00\x00\x00"
                      "aX\x05\x00\x00\x00"
                      "utf-8\x86R."sv),
                StatusCode::kUnimplemented, "only latin1");
  // NEWOBJ on a function.
  EXPECT_STATUS(Parse("\x80\x02"
                      "c_codecs\nencode\n)\x81."sv),
                StatusCode::kDataLoss, "not a class");
  // NEWOBJ / NEWOBJ_EX on OrderedDict are fine.
  EXPECT_NE(ParseOk("\x80\x02"
                    "ccollections\nOrderedDict\n)\x81."sv)
                ->AsDict(),
            nullptr);
  EXPECT_NE(ParseOk("\x80\x04"
                    "ccollections\nOrderedDict\n)}\x92."sv)
                ->AsDict(),
            nullptr);
}

// ---------------------------------------------------------------------------
// Opcode families.

TEST(PickleOpcodes, Integers) {
  EXPECT_EQ(*ParseOk("K\xff."sv)->AsInt(), 255);                // BININT1
  EXPECT_EQ(*ParseOk("M\x34\x12."sv)->AsInt(), 0x1234);         // BININT2
  EXPECT_EQ(*ParseOk("J\xfe\xff\xff\xff."sv)->AsInt(), -2);     // BININT
  EXPECT_EQ(*ParseOk("I-42\n."sv)->AsInt(), -42);               // INT
  EXPECT_EQ(std::get<bool>(ParseOk("I01\n."sv)->value), true);  // INT bool spelling
  EXPECT_EQ(std::get<bool>(ParseOk("I00\n."sv)->value), false);
  EXPECT_EQ(*ParseOk("L123L\n."sv)->AsInt(), 123);                          // LONG
  EXPECT_EQ(*ParseOk("\x80\x02\x8a\x00."sv)->AsInt(), 0);                   // LONG1 empty = 0
  EXPECT_EQ(*ParseOk("\x80\x02\x8a\x02\x00\x80."sv)->AsInt(), -32768);      // LONG1 80 00 -> -2^15
  EXPECT_EQ(*ParseOk("\x80\x02\x8a\x02\xff\x00."sv)->AsInt(), 255);         // 00 sign byte kept
  EXPECT_EQ(*ParseOk("\x80\x02\x8b\x01\x00\x00\x00\xff."sv)->AsInt(), -1);  // LONG4
  // INT64_MIN fits; 2^63 does not.
  EXPECT_EQ(*ParseOk("\x80\x02\x8a\x08\x00\x00\x00\x00\x00\x00\x00\x80."sv)->AsInt(),
            std::numeric_limits<std::int64_t>::min());
  PyRef big = ParseOk("\x80\x02\x8a\x09\x00\x00\x00\x00\x00\x00\x00\x80\x00."sv);
  ASSERT_NE(big->AsBigInt(), nullptr);
  EXPECT_EQ(big->AsBigInt()->le_bytes.size(), 9u);
  // Text LONG 2^70 = 0x40 followed by 8 zero bytes + one more: 2^70 = 0x400000000000000000.
  PyRef p70 = ParseOk("L1180591620717411303424L\n."sv);
  ASSERT_NE(p70->AsBigInt(), nullptr);
  EXPECT_EQ(p70->AsBigInt()->le_bytes, std::vector<std::uint8_t>({0, 0, 0, 0, 0, 0, 0, 0, 0x40}));
  // -2^70 as Python pickles it: LONG1 9 bytes 00 x8 c0; the same value in text.
  PyRef m70 = ParseOk("\x80\x02\x8a\x09\x00\x00\x00\x00\x00\x00\x00\x00\xc0."sv);
  ASSERT_NE(m70->AsBigInt(), nullptr);
  EXPECT_EQ(m70->AsBigInt()->le_bytes, std::vector<std::uint8_t>({0, 0, 0, 0, 0, 0, 0, 0, 0xc0}));
  EXPECT_EQ(*ParseOk("L-1180591620717411303424\n."sv)->AsBigInt(), *m70->AsBigInt());
  // A redundant sign byte is stripped: ff ff -> -1 as int64.
  EXPECT_EQ(*ParseOk("\x80\x02\x8a\x0a\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff."sv)->AsInt(), -1);
  EXPECT_STATUS(Parse("I12x\n."sv), StatusCode::kDataLoss, "expected a decimal integer");
  EXPECT_STATUS(Parse("\x80\x02\x8b\x00\x00\x00\x80."sv), StatusCode::kDataLoss, "negative length");
}

TEST(PickleOpcodes, Floats) {
  EXPECT_EQ(std::get<double>(ParseOk("F-1.25\n."sv)->value), -1.25);
  EXPECT_TRUE(std::isinf(std::get<double>(ParseOk("Finf\n."sv)->value)));
  // BINFLOAT is big-endian: 3f f8 00.. = 1.5
  EXPECT_EQ(std::get<double>(ParseOk("G\x3f\xf8\x00\x00\x00\x00\x00\x00."sv)->value), 1.5);
  EXPECT_STATUS(Parse("F1.5x\n."sv), StatusCode::kDataLoss, "expected a float");
}

TEST(PickleOpcodes, StringsAndBytes) {
  // STRING with escapes: 'a\n\x41\101\'' -> "a\nAA'"
  EXPECT_EQ(*ParseOk("S'a\\n\\x41\\101\\''\n."sv)->AsString(), "a\nAA'");
  // BINSTRING / SHORT_BINSTRING are latin-1: byte e9 is U+00E9, UTF-8 c3 a9.
  EXPECT_EQ(*ParseOk("T\x02\x00\x00\x00"
                     "a\xe9."sv)
                 ->AsString(),
            "a\xc3\xa9");
  EXPECT_EQ(*ParseOk("U\x01\xe9."sv)->AsString(), "\xc3\xa9");
  // UNICODE is raw-unicode-escape: \u20ac is the euro sign, e2 82 ac.
  EXPECT_EQ(*ParseOk("V\\u20acx\n."sv)->AsString(),
            "\xe2\x82\xac"
            "x");
  // An escaped backslash before 'u' is not an escape.
  EXPECT_EQ(*ParseOk("V\\\\u\n."sv)->AsString(), "\\\\u");
  EXPECT_EQ(*ParseOk("X\x03\x00\x00\x00"
                     "abc."sv)
                 ->AsString(),
            "abc");
  EXPECT_EQ(*ParseOk("\x8c\x02"
                     "\xc3\xa9."sv)
                 ->AsString(),
            "\xc3\xa9");
  EXPECT_EQ(*ParseOk("\x8d\x01\x00\x00\x00\x00\x00\x00\x00"
                     "z."sv)
                 ->AsString(),
            "z");
  EXPECT_STATUS(Parse("X\x01\x00\x00\x00\xff."sv), StatusCode::kDataLoss, "invalid UTF-8");
  EXPECT_STATUS(Parse("S'abc\n."sv), StatusCode::kDataLoss, "must be quoted");
  auto bytes_of = [](const PyRef& v) {
    const PyBytes* b = std::get_if<PyBytes>(&v->value);
    return b == nullptr ? std::vector<std::uint8_t>{0xde, 0xad} : b->data;
  };
  EXPECT_EQ(bytes_of(ParseOk("B\x02\x00\x00\x00\x01\x02."sv)), std::vector<std::uint8_t>({1, 2}));
  EXPECT_EQ(bytes_of(ParseOk("C\x01\x07."sv)), std::vector<std::uint8_t>({7}));
  EXPECT_EQ(bytes_of(ParseOk("\x8e\x01\x00\x00\x00\x00\x00\x00\x00\x09."sv)),
            std::vector<std::uint8_t>({9}));
  EXPECT_EQ(bytes_of(ParseOk("C\x00."sv)), std::vector<std::uint8_t>());
}

TEST(PickleOpcodes, SingletonsTuplesAndLists) {
  EXPECT_TRUE(ParseOk("N."sv)->IsNone());
  EXPECT_EQ(std::get<bool>(ParseOk("\x88."sv)->value), true);
  EXPECT_EQ(std::get<bool>(ParseOk("\x89."sv)->value), false);
  EXPECT_EQ(ParseOk(")."sv)->AsTuple()->items.size(), 0u);
  EXPECT_EQ(ParseOk("NN\x86."sv)->AsTuple()->items.size(), 2u);
  EXPECT_EQ(ParseOk("NNN\x87."sv)->AsTuple()->items.size(), 3u);
  EXPECT_EQ(ParseOk("(NNNNt."sv)->AsTuple()->items.size(), 4u);
  // [1, 'a', (2,)] at protocol 0, exactly as CPython writes it.
  PyRef l = ParseOk("(lp0\nI1\naVa\np1\na(I2\ntp2\na."sv);
  const PyList* list = l->AsList();
  ASSERT_NE(list, nullptr);
  ASSERT_EQ(list->size(), 3u);
  EXPECT_EQ(*(*list)[0]->AsInt(), 1);
  EXPECT_EQ(*(*list)[1]->AsString(), "a");
  EXPECT_EQ(*(*list)[2]->AsTuple()->items[0]->AsInt(), 2);
  // EMPTY_LIST + APPENDS, and LIST from a MARK.
  EXPECT_EQ(ParseOk("](K\x01K\x02"
                    "e."sv)
                ->AsList()
                ->size(),
            2u);
  EXPECT_EQ(ParseOk("(K\x01l."sv)->AsList()->size(), 1u);
  // Sets are lists: EMPTY_SET + ADDITEMS, FROZENSET.
  EXPECT_EQ(ParseOk("\x80\x04\x8f(K\x01K\x02\x90."sv)->AsList()->size(), 2u);
  EXPECT_EQ(ParseOk("\x80\x04(K\x01\x91."sv)->AsList()->size(), 1u);
  // APPEND to a set and ADDITEMS to a list are refused, as in Python.
  EXPECT_STATUS(Parse("\x80\x04\x8fK\x01"
                      "a."sv),
                StatusCode::kDataLoss, "expected a list");
  EXPECT_STATUS(Parse("](K\x01\x90."sv), StatusCode::kDataLoss, "expected a set");
  EXPECT_STATUS(Parse("\x80\x04(\x91(K\x01\x90."sv), StatusCode::kDataLoss, "frozen");
}

TEST(PickleOpcodes, Dicts) {
  // DICT from a MARK, SETITEM, SETITEMS; keys 1 and True are the same key
  // (Python keeps the first key and the last value).
  PyRef d = ParseOk(
      "(K\x01X\x01\x00\x00\x00"
      "ad"
      "X\x01\x00\x00\x00"
      "bK\x02s"
      "(\x88K\x03N\x89u."sv);
  const PyDict* dict = d->AsDict();
  ASSERT_NE(dict, nullptr);
  ASSERT_EQ(dict->items.size(), 3u);
  EXPECT_EQ(*dict->items[0].first->AsInt(), 1);
  EXPECT_EQ(*dict->items[0].second->AsInt(), 3);
  EXPECT_EQ(*dict->items[1].first->AsString(), "b");
  EXPECT_TRUE(dict->items[2].first->IsNone());
  // Tuple keys work, list keys do not.
  EXPECT_EQ(ParseOk("}K\x01K\x02\x86N"
                    "s."sv)
                ->AsDict()
                ->items.size(),
            1u);
  EXPECT_STATUS(Parse("}]N"
                      "s."sv),
                StatusCode::kDataLoss, "unhashable dict key of type list");
  EXPECT_STATUS(Parse("(K\x01"
                      "d."sv),
                StatusCode::kDataLoss, "odd number");
}

TEST(PickleOpcodes, MemoAndStackManipulation) {
  // PUT/GET text, BINPUT/BINGET, LONG_BINPUT/LONG_BINGET, MEMOIZE: each
  // recalls the same object.
  PyRef t = ParseOk(
      "(X\x01\x00\x00\x00"
      "ap7\ng7\nq\x09h\x09r\x00\x01\x00\x00j\x00\x01\x00\x00t."sv);
  ASSERT_EQ(t->AsTuple()->items.size(), 4u);
  for (const PyRef& item : t->AsTuple()->items) EXPECT_EQ(item.get(), t->AsTuple()->items[0].get());
  // None MEMOIZE(0), 5 MEMOIZE(1), POP POP, BINGET 0, BINGET 1, TUPLE2.
  PyRef m = ParseOk(
      "\x80\x04"
      "N"
      "\x94"
      "K\x05"
      "\x94"
      "00"
      "h\x00"
      "h\x01"
      "\x86"
      "."sv);
  EXPECT_TRUE(m->AsTuple()->items[0]->IsNone());
  EXPECT_EQ(*m->AsTuple()->items[1]->AsInt(), 5);
  // DUP, POP, POP_MARK.
  EXPECT_EQ(ParseOk("K\x01"
                    "2\x86."sv)
                ->AsTuple()
                ->items.size(),
            2u);
  EXPECT_EQ(*ParseOk("K\x01K\x02"
                     "0."sv)
                 ->AsInt(),
            1);
  EXPECT_EQ(*ParseOk("K\x01(K\x02K\x03"
                     "1."sv)
                 ->AsInt(),
            1);
  // POP with nothing above a MARK pops the MARK (CPython's behaviour).
  EXPECT_EQ(*ParseOk("K\x01(0."sv)->AsInt(), 1);
}

// ---------------------------------------------------------------------------
// Malformed input.

TEST(PickleErrors, Protocol5IsUnimplemented) {
  EXPECT_STATUS(Parse("\x80\x05N."sv), StatusCode::kUnimplemented, "pickle protocol 5");
  EXPECT_STATUS(Parse("\x80\x04\x96\x00\x00\x00\x00\x00\x00\x00\x00."sv),
                StatusCode::kUnimplemented, "BYTEARRAY8 at byte 2 is a protocol 5 opcode");
}

TEST(PickleErrors, MemoMiss) {
  EXPECT_STATUS(Parse("Nq\x00h\x07."sv), StatusCode::kDataLoss,
                "BINGET at byte 3: memo has no entry 7");
  EXPECT_STATUS(Parse("g3\n."sv), StatusCode::kDataLoss, "GET at byte 0: memo has no entry 3");
}

TEST(PickleErrors, StackUnderflowAndMarkMisuse) {
  EXPECT_STATUS(Parse("]a."sv), StatusCode::kDataLoss, "APPEND at byte 1: stack underflow");
  EXPECT_STATUS(Parse("N\x86."sv), StatusCode::kDataLoss, "TUPLE2 at byte 1: stack underflow");
  // A MARK hides what is below it.
  EXPECT_STATUS(Parse("N(\x85."sv), StatusCode::kDataLoss, "above the last MARK");
  EXPECT_STATUS(Parse("NNt."sv), StatusCode::kDataLoss, "TUPLE at byte 2: no MARK");
  EXPECT_STATUS(Parse("(N."sv), StatusCode::kDataLoss, "STOP at byte 2");
  EXPECT_STATUS(Parse("NN."sv), StatusCode::kDataLoss, "found 2 values");
  EXPECT_STATUS(Parse("."sv), StatusCode::kDataLoss, "found 0 values");
  EXPECT_STATUS(Parse("Nb."sv), StatusCode::kDataLoss, "BUILD at byte 1: stack underflow");
  EXPECT_STATUS(Parse("\xffN."sv), StatusCode::kDataLoss, "opcode 0xff at byte 0: unknown opcode");
}

TEST(PickleErrors, Truncation) {
  EXPECT_STATUS(Parse(""sv), StatusCode::kOutOfRange, "ended without STOP");
  EXPECT_STATUS(Parse("N"sv), StatusCode::kOutOfRange, "truncated at byte 1");
  EXPECT_STATUS(Parse("X\x05\x00\x00\x00"
                      "ab"sv),
                StatusCode::kOutOfRange, "truncated at byte 7 while reading BINUNICODE");
  EXPECT_STATUS(Parse("J\x01\x02"sv), StatusCode::kOutOfRange, "while reading BININT");
  EXPECT_STATUS(Parse("cos\nsys"sv), StatusCode::kOutOfRange, "while reading GLOBAL");
}

TEST(PickleErrors, EveryPrefixOfAValidPickleIsOutOfRange) {
  for (std::string_view fixture : {kNumpyP2, kNumpyP3, kNumpyP4, kTorchStateDict}) {
    for (std::size_t n = 0; n < fixture.size(); ++n) {
      auto r = Parse(fixture.substr(0, n));
      ASSERT_FALSE(r.ok()) << "prefix " << n;
      EXPECT_EQ(r.status().code(), StatusCode::kOutOfRange) << n << ": " << r.status().ToString();
    }
  }
}

// Corrupted pickles: never a crash (ASan runs this too), and every refusal is
// one of the reader's input errors with a message (never kInternal, which
// would be our bug), the same on a second read. A corruption that rewrote
// every byte to its old value is the valid pickle and must still parse. Both
// outcomes must occur: a flip inside the numpy fixtures' raw array bytes
// changes data, not structure, so some corruptions are valid pickles.
TEST(PickleErrors, RandomByteFlipsGiveAnInputErrorOrAValue) {
  std::mt19937 rng(20240611);
  int ok = 0;
  int failed = 0;
  int unchanged = 0;
  for (std::string_view fixture : {kNumpyP2, kNumpyP3, kNumpyP4, kTorchStateDict}) {
    for (int trial = 0; trial < 1500; ++trial) {
      std::string s(fixture);
      const int flips = 1 + static_cast<int>(rng() % 4);
      for (int f = 0; f < flips; ++f) {
        s[rng() % s.size()] = static_cast<char>(rng() & 0xff);
      }
      auto r = Parse(s);
      auto again = Parse(s);
      ASSERT_EQ(r.ok(), again.ok()) << "trial " << trial;
      if (s == fixture) {
        ++unchanged;
        EXPECT_TRUE(r.ok()) << r.status().ToString();
      }
      if (r.ok()) {
        ++ok;
        EXPECT_EQ(r->value->KindName(), again->value->KindName());
        EXPECT_EQ(r->bytes_consumed, again->bytes_consumed);
        EXPECT_LE(r->bytes_consumed, s.size());
        continue;
      }
      ++failed;
      const StatusCode code = r.status().code();
      EXPECT_TRUE(code == StatusCode::kDataLoss || code == StatusCode::kOutOfRange ||
                  code == StatusCode::kInvalidArgument || code == StatusCode::kUnimplemented ||
                  code == StatusCode::kResourceExhausted || code == StatusCode::kPermissionDenied)
          << "trial " << trial << ": " << r.status().ToString();
      EXPECT_FALSE(r.status().message().empty());
      EXPECT_EQ(r.status().ToString(), again.status().ToString());
    }
  }
  RecordProperty("accepted", ok);
  RecordProperty("unchanged", unchanged);
  EXPECT_GT(ok, 0);
  EXPECT_GT(failed, 1000);  // most corruptions hit structure, and are refused
}

// ---------------------------------------------------------------------------
// Limits, cycles and depth.

TEST(PickleLimitsTest, HugeDeclaredLengthsAreNotAllocated) {
  // BINBYTES8 declaring 2^62 bytes.
  EXPECT_STATUS(Parse("\x8e\x00\x00\x00\x00\x00\x00\x00\x40."sv), StatusCode::kOutOfRange,
                "while reading BINBYTES8");
  EXPECT_STATUS(Parse("\x8d\xff\xff\xff\xff\xff\xff\xff\xff."sv), StatusCode::kOutOfRange,
                "while reading BINUNICODE8");
  EXPECT_STATUS(Parse("\x80\x04\x95\x00\x00\x00\x00\x00\x00\x01\x00N."sv), StatusCode::kOutOfRange,
                "while reading FRAME");
  PickleLimits small;
  small.max_total_bytes = 8;
  EXPECT_STATUS(Parse("(C\x05"
                      "abcdeC\x05"
                      "abcdet."sv,
                      small),
                StatusCode::kResourceExhausted, "max_total_bytes");
}

TEST(PickleLimitsTest, ObjectCount) {
  PickleLimits small;
  small.max_objects = 10;
  EXPECT_TRUE(Parse("(NNNNNNNNNt."sv, small).ok());  // 9 Nones + the tuple
  EXPECT_STATUS(Parse("(NNNNNNNNNNt."sv, small), StatusCode::kResourceExhausted, "max_objects");
  // DUP and GET create nothing but still cannot grow the stack without bound.
  EXPECT_STATUS(Parse("N2222222222222."sv, small), StatusCode::kResourceExhausted, "stack deeper");
}

TEST(PickleLimitsTest, NestingDepth) {
  // 300 MARKs then 300 TUPLEs build (), ((),), (((),),), ...: the k-th tuple
  // has k-1 containers inside it, so the 258th exceeds the default 256.
  std::string deep = std::string(300, '(') + std::string(300, 't') + ".";
  EXPECT_STATUS(Parse(deep), StatusCode::kResourceExhausted, "max_nesting_depth");
  std::string ok = std::string(100, '(') + std::string(100, 't') + ".";
  EXPECT_TRUE(Parse(ok).ok());
  // A million MARKs and EMPTY_LISTs do not overflow anything.
  std::string marks(1000000, '(');
  marks += "N.";
  EXPECT_STATUS(Parse(marks), StatusCode::kDataLoss, "MARK");
  std::string lists;
  for (int i = 0; i < 100000; ++i) lists += "]";
  for (int i = 0; i < 99999; ++i) lists += "a";
  lists += ".";
  EXPECT_STATUS(Parse(lists), StatusCode::kResourceExhausted, "max_nesting_depth");
}

TEST(PickleLimitsTest, CyclesAreRefused) {
  // l = []; l.append(l): EMPTY_LIST BINPUT 0 BINGET 0 APPEND
  EXPECT_STATUS(Parse("]q\x00h\x00"
                      "a."sv),
                StatusCode::kDataLoss, "cannot contain itself");
  // d = {}; d[1] = d
  EXPECT_STATUS(Parse("}q\x00K\x01h\x00"
                      "s."sv),
                StatusCode::kDataLoss, "cannot contain itself");
  // a = []; b = [a]; a.append(b): a is frozen once it sits in b.
  EXPECT_STATUS(Parse("]q\x00]q\x01h\x00"
                      "a"
                      "0"
                      "h\x00h\x01"
                      "a."sv),
                StatusCode::kDataLoss, "late mutation");
  // Shared (acyclic) references are fine: [x, x].
  PyRef v = ParseOk(
      "](]q\x00h\x00"
      "e."sv);
  EXPECT_EQ(v->AsList()->at(0).get(), v->AsList()->at(1).get());
}

// ---------------------------------------------------------------------------
// Reference data.

TEST(PickleReference, SddpgBiasPickle) {
  const std::string path = sddpg::testing::ReferencePath("sddpg_bw_5_bias.p");
  SDDPG_REQUIRE_REFERENCE(path);
  auto bytes = ReadFileBytes(path);
  ASSERT_TRUE(bytes.ok());
  auto r = ParsePickle(*bytes);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->bytes_consumed, bytes->size());
  const PyList* list = r->value->AsList();
  ASSERT_NE(list, nullptr);
  ASSERT_FALSE(list->empty());
  const NdArray* first = (*list)[0]->AsNdArray();
  ASSERT_NE(first, nullptr);
  EXPECT_EQ(first->ShapeString(), "(256,)");
  // pickletools shows the rawdata starting b'6\x83u>' = 36 83 75 3e.
  const std::uint8_t le[4] = {0x36, 0x83, 0x75, 0x3e};
  float expected;
  std::memcpy(&expected, le, 4);
  EXPECT_EQ(first->At(0), expected);
}

TEST(PickleReference, LegacyTorchFileIsAChainOfPickles) {
  const std::string path = sddpg::testing::ReferencePath("ddpg.pt");
  SDDPG_REQUIRE_REFERENCE(path);
  auto bytes = ReadFileBytes(path);
  ASSERT_TRUE(bytes.ok());
  std::span<const std::uint8_t> rest(*bytes);
  std::vector<PyRef> values;
  for (int i = 0; i < 5; ++i) {
    auto r = ParsePickle(rest);
    ASSERT_TRUE(r.ok()) << i << ": " << r.status().ToString();
    values.push_back(r->value);
    rest = rest.subspan(r->bytes_consumed);
  }
  ASSERT_NE(values[0]->AsBigInt(), nullptr);
  EXPECT_EQ(*values[1]->AsInt(), 1001);
  ASSERT_NE(values[3]->AsDict(), nullptr);
  const auto& sd = values[3]->AsDict()->items;
  ASSERT_FALSE(sd.empty());
  EXPECT_EQ(*sd[0].first->AsString(), "fc1.weight");
  const TorchTensorRef* w = sd[0].second->AsTorchTensor();
  ASSERT_NE(w, nullptr);
  // From pickletools: storage '1292119184', 5632 floats, size (256, 22), stride (22, 1).
  EXPECT_EQ(w->storage_key, "1292119184");
  EXPECT_EQ(w->storage_numel, 5632);
  EXPECT_EQ(w->shape, std::vector<std::int64_t>({256, 22}));
  EXPECT_EQ(w->stride, std::vector<std::int64_t>({22, 1}));
  ASSERT_NE(values[4]->AsList(), nullptr);
  EXPECT_EQ(*values[4]->AsList()->at(0)->AsString(), "1292119184");
}

// ---------------------------------------------------------------------------
// NdArray and KindName.

TEST(NdArrayTest, Helpers) {
  EXPECT_EQ(DTypeName(DType::kFloat32), "f4");
  EXPECT_EQ(DTypeName(DType::kInt64), "i8");
  EXPECT_EQ(DTypeSize(DType::kFloat64), 8);
  EXPECT_EQ(DTypeSize(DType::kInt32), 4);
  NdArray a;
  a.shape = {256, 24};
  EXPECT_EQ(a.ShapeString(), "(256, 24)");
  EXPECT_EQ(a.NumElements(), 6144);
  a.shape = {};
  EXPECT_EQ(a.ShapeString(), "()");
  EXPECT_EQ(a.NumElements(), 1);
  a.shape = {-1};
  EXPECT_EQ(a.NumElements(), -1);
  a.shape = {std::int64_t{1} << 40, std::int64_t{1} << 40};
  EXPECT_EQ(a.NumElements(), -1);
  // At() never reads past data.
  a.shape = {4};
  a.data = {0, 0, 0x80, 0x3f};
  EXPECT_EQ(a.At(0), 1.0);
  EXPECT_TRUE(std::isnan(a.At(1)));
  EXPECT_TRUE(std::isnan(a.At(-1)));
}

NdArray Make(DType dtype, const void* values, std::size_t n) {
  NdArray a;
  a.dtype = dtype;
  a.shape = {static_cast<std::int64_t>(n)};
  a.data.resize(n * DTypeSize(dtype));
  std::memcpy(a.data.data(), values, a.data.size());
  return a;
}

TEST(NdArrayTest, ToFloat32) {
  const double d[] = {0.5, -3.0, std::numeric_limits<double>::infinity()};
  auto f = Make(DType::kFloat64, d, 3).ToFloat32();
  ASSERT_TRUE(f.ok());
  EXPECT_EQ((*f)[0], 0.5f);
  EXPECT_EQ((*f)[1], -3.0f);
  EXPECT_TRUE(std::isinf((*f)[2]));
  const double too_big[] = {1.0, 1e300};
  EXPECT_STATUS(Make(DType::kFloat64, too_big, 2).ToFloat32(), StatusCode::kInvalidArgument,
                "element 1");
  const std::int64_t ints[] = {16777216, -16777216};  // +-2^24 are exact
  EXPECT_TRUE(Make(DType::kInt64, ints, 2).ToFloat32().ok());
  const std::int64_t big[] = {16777217};
  EXPECT_STATUS(Make(DType::kInt64, big, 1).ToFloat32(), StatusCode::kInvalidArgument,
                "cannot hold exactly");
  const std::int32_t i4[] = {7, -16777217};
  EXPECT_STATUS(Make(DType::kInt32, i4, 2).ToFloat32(), StatusCode::kInvalidArgument, "-16777217");
  NdArray bad;
  bad.shape = {3};
  EXPECT_STATUS(bad.ToFloat32(), StatusCode::kInvalidArgument, "does not match");
}

TEST(PyObjectTest, KindNames) {
  PyObject o;
  EXPECT_EQ(o.KindName(), "None");
  o.value = PyList{};
  EXPECT_EQ(o.KindName(), "list");
  o.value = PyDict{};
  EXPECT_EQ(o.KindName(), "dict");
  o.value = NdArray{};
  EXPECT_EQ(o.KindName(), "ndarray");
  o.value = TorchTensorRef{};
  EXPECT_EQ(o.KindName(), "torch tensor");
}

}  // namespace
}  // namespace sddpg::formats
