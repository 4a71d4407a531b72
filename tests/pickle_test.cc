// Tests of the restricted pickle reader: refusal of everything outside the
// allow-list, each opcode family, malformed input, the resource limits, and
// the NdArray and PyObject helpers. The numpy and torch cases are in
// pickle_numpy_test.cc and pickle_torch_test.cc.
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

#include "pickle_test_util.h"
#include "test_util.h"

namespace sddpg::formats {
namespace {

using namespace std::literals;
using namespace pickle_test_util;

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
