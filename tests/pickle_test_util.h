// Helpers and fixtures shared by the pickle reader's tests
// (pickle_test.cc, pickle_numpy_test.cc, pickle_torch_test.cc).
//
// Every fixture is a byte string assembled by hand, one opcode a line, in
// the notation of `python3 -m pickletools`. The numpy ones were checked
// against what CPython's pickler emits for numpy's __reduce__ output
// (ndarray -> _reconstruct(ndarray, (0,), b'b') + BUILD state, dtype ->
// dtype('f4', False, True) + BUILD (3, '<', None, None, None, -1, -1, 0)).
// Note: "\x00" "b" is split because a C++ \x escape swallows every hex digit
// that follows it.
#ifndef SDDPG_TESTS_PICKLE_TEST_UTIL_H_
#define SDDPG_TESTS_PICKLE_TEST_UTIL_H_

#include <cstdint>
#include <cstring>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/formats/pickle.h"

namespace sddpg::formats::pickle_test_util {

using namespace std::literals;

inline std::span<const std::uint8_t> Span(std::string_view s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

inline StatusOr<PickleResult> Parse(std::string_view s, const PickleLimits& limits = {}) {
  return ParsePickle(Span(s), limits);
}

inline PyRef ParseOk(std::string_view s) {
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

inline std::vector<float> Floats(const NdArray& a) {
  std::vector<float> v(a.data.size() / 4);
  std::memcpy(v.data(), a.data.data(), v.size() * 4);
  return v;
}

// ---------------------------------------------------------------------------
// numpy arrays: the float32 array [1.0, 2.0, -0.5], shape (3,).
// Little-endian f4: 1.0 = 00 00 80 3f, 2.0 = 00 00 00 40, -0.5 = 00 00 00 bf.

// Protocol 3, as numpy.ndarray.__reduce__ pickles from Python 3.
inline constexpr std::string_view kNumpyP3 =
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
inline constexpr std::string_view kNumpyP2 =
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
inline constexpr std::string_view kNumpyP4 =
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
inline std::string NumpyP3(std::string_view shape_ops, std::string_view dtype_name,
                           std::string_view order, bool fortran, std::string_view rawdata_op) {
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

// A torch state_dict fragment in the style of the legacy .pt file:
// OrderedDict({'fc.weight': Parameter(_rebuild_tensor_v2(...)), 'fc.bias': ...})
// plus the `_metadata` BUILD.
inline constexpr std::string_view kTorchStateDict =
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

}  // namespace sddpg::formats::pickle_test_util

#endif  // SDDPG_TESTS_PICKLE_TEST_UTIL_H_
