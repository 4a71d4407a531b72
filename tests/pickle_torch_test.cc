// Tests of the restricted pickle reader: OrderedDict, torch storages and
// tensors (persistent ids, _rebuild_tensor*, _rebuild_parameter, the legacy
// .pt chain of pickles), and the published SDDPG reference pickles.
#include "sddpg/formats/pickle.h"

#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "pickle_test_util.h"
#include "sddpg/base/file_util.h"
#include "test_util.h"

namespace sddpg::formats {
namespace {

using namespace std::literals;
using namespace pickle_test_util;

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

}  // namespace
}  // namespace sddpg::formats
