// Energy profiles: the published numbers (LOIHI.md) and the lookup/derived
// helpers, checked against values worked out by hand.
#include "sddpg/loihi_model/energy_profile.h"

#include <gtest/gtest.h>

#include <utility>

#include <set>
#include <string>

namespace sddpg::loihi {
namespace {

TEST(EnergyProfileTest, Davies2018Table2) {
  const StatusOr<const EnergyProfile*> r = FindEnergyProfile("davies2018");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const EnergyProfile& p = **r;
  EXPECT_EQ(p.name, "davies2018");
  EXPECT_NE(p.source.find("IEEE Micro"), std::string_view::npos);
  EXPECT_DOUBLE_EQ(p.synaptic_op_pj.value, 23.6);
  EXPECT_DOUBLE_EQ(p.synaptic_op_ns.value, 3.5);
  // Davies 2018 does not tell the encodings apart: one cost for both.
  EXPECT_DOUBLE_EQ(p.synaptic_op_sparse_pj.value, 23.6);
  EXPECT_DOUBLE_EQ(p.synaptic_op_sparse_ns.value, 3.5);
  EXPECT_DOUBLE_EQ(p.compartment_active_pj.value, 81.0);
  EXPECT_DOUBLE_EQ(p.compartment_active_ns.value, 8.4);
  EXPECT_DOUBLE_EQ(p.compartment_inactive_pj.value, 52.0);
  EXPECT_DOUBLE_EQ(p.compartment_inactive_ns.value, 5.3);
  EXPECT_DOUBLE_EQ(p.spike_within_tile_pj.value, 1.7);
  EXPECT_DOUBLE_EQ(p.spike_within_tile_ns.value, 2.1);
  EXPECT_DOUBLE_EQ(p.hop_east_west_pj.value, 3.0);
  EXPECT_DOUBLE_EQ(p.hop_east_west_ns.value, 4.1);
  EXPECT_DOUBLE_EQ(p.hop_north_south_pj.value, 4.0);
  EXPECT_DOUBLE_EQ(p.hop_north_south_ns.value, 6.5);
  // Not published by this source.
  EXPECT_DOUBLE_EQ(p.message_in_pj.value, 0.0);
  EXPECT_DOUBLE_EQ(p.message_in_ns.value, 0.0);
  EXPECT_DOUBLE_EQ(p.message_out_pj.value, 0.0);
}

TEST(EnergyProfileTest, SanafeCalibratedSet) {
  const StatusOr<const EnergyProfile*> r = FindEnergyProfile("sanafe");
  ASSERT_TRUE(r.ok());
  const EnergyProfile& p = **r;
  EXPECT_NE(p.source.find("SANA-FE"), std::string_view::npos);
  EXPECT_DOUBLE_EQ(p.synaptic_op_pj.value, 35.5);
  EXPECT_DOUBLE_EQ(p.synaptic_op_ns.value, 3.8);
  // SANA-FE's loihi_sparse_synapse: cheaper in energy, slower per entry.
  EXPECT_DOUBLE_EQ(p.synaptic_op_sparse_pj.value, 33.6);
  EXPECT_DOUBLE_EQ(p.synaptic_op_sparse_ns.value, 4.7);
  EXPECT_EQ(p.link_buffer_messages, 16);
  // Access 51.2 pJ / 6.0 ns; an updated compartment adds 21.6 pJ / 3.7 ns.
  EXPECT_DOUBLE_EQ(p.compartment_inactive_pj.value, 51.2);
  EXPECT_DOUBLE_EQ(p.compartment_inactive_ns.value, 6.0);
  EXPECT_DOUBLE_EQ(p.compartment_active_pj.value, 72.8);
  EXPECT_DOUBLE_EQ(p.compartment_active_ns.value, 9.7);
  EXPECT_DOUBLE_EQ(p.spike_out_pj.value, 69.3);
  EXPECT_DOUBLE_EQ(p.spike_out_ns.value, 30.0);
  EXPECT_DOUBLE_EQ(p.message_out_pj.value, 111.0);
  EXPECT_DOUBLE_EQ(p.message_out_ns.value, 5.1);
  EXPECT_DOUBLE_EQ(p.message_in_ns.value, 16.0);
  EXPECT_DOUBLE_EQ(p.hop_north_south_pj.value, 4.2);
  EXPECT_DOUBLE_EQ(p.hop_north_south_ns.value, 6.5);
  EXPECT_DOUBLE_EQ(p.hop_east_west_pj.value, 3.0);
  EXPECT_DOUBLE_EQ(p.hop_east_west_ns.value, 4.1);
}

TEST(EnergyProfileTest, UnknownNameListsKnownOnes) {
  const StatusOr<const EnergyProfile*> r = FindEnergyProfile("truenorth");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find("'truenorth'"), std::string::npos);
  EXPECT_NE(r.status().message().find("davies2018, sanafe"), std::string::npos);
  // Exact match only.
  EXPECT_FALSE(FindEnergyProfile("Davies2018").ok());
  EXPECT_FALSE(FindEnergyProfile("").ok());
}

TEST(EnergyProfileTest, NamesUniqueAndSourced) {
  std::set<std::string_view> names;
  for (const EnergyProfile& p : EnergyProfiles()) {
    EXPECT_TRUE(names.insert(p.name).second) << p.name;
    EXPECT_FALSE(p.source.empty()) << p.name;
    const StatusOr<const EnergyProfile*> found = FindEnergyProfile(p.name);
    ASSERT_TRUE(found.ok());
    EXPECT_EQ(*found, &p);
  }
  EXPECT_EQ(names.size(), 2u);
}

TEST(BarrierTest, DaviesIsLinearInTileCount) {
  const EnergyProfile& d = kDavies2018Profile;
  EXPECT_DOUBLE_EQ(BarrierTime(d, 1).value, 113.0);
  EXPECT_DOUBLE_EQ(BarrierTime(d, 32).value, 465.0);
  EXPECT_DOUBLE_EQ(BarrierTime(d, 0).value, 113.0);  // treated as 1 tile
  // 113 + 16 * (465 - 113) / 31 = 113 + 181.677... = 294.677...
  EXPECT_NEAR(BarrierTime(d, 17).value, 294.677419, 1e-5);
  // Two chips (64 tiles) extrapolate the line: 465 + 32 * 352 / 31 = 828.354...
  EXPECT_NEAR(BarrierTime(d, 64).value, 828.354839, 1e-5);
  EXPECT_EQ(BarrierCurveText(d.barrier), "linear 1..32 tiles: 113..465 ns");
}

TEST(BarrierTest, SanafeIsAStepTableByTileCount) {
  // SANA-FE's loihi.yaml: {1: 0.6, 2: 1.0, 4: 1.4, 29: 1.8} us, the value of
  // the largest key not above the tile count.
  const EnergyProfile& s = kSanafeProfile;
  const std::pair<int, double> expected[] = {
      {0, 600.0},  {1, 600.0},   {2, 1000.0},  {3, 1000.0},  {4, 1400.0},
      {5, 1400.0}, {28, 1400.0}, {29, 1800.0}, {32, 1800.0}, {40, 1800.0},
  };
  for (const auto& [tiles, ns] : expected) {
    EXPECT_DOUBLE_EQ(BarrierTime(s, tiles).value, ns) << tiles << " tiles";
  }
  EXPECT_EQ(BarrierCurveText(s.barrier), "steps {1: 600, 2: 1000, 4: 1400, 29: 1800} ns by tiles");
}

TEST(BarrierTest, CurvesAreValidated) {
  for (const EnergyProfile& p : EnergyProfiles()) {
    EXPECT_TRUE(ValidateBarrierCurve(p.name, p.barrier).ok()) << p.name;
  }
  BarrierCurve c = kSanafeProfile.barrier;
  c.points[2].tiles = 2;  // not ascending
  const Status bad = ValidateBarrierCurve("x", c);
  EXPECT_EQ(bad.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("not above the previous one"), std::string::npos);
  c = kSanafeProfile.barrier;
  c.count = 0;
  EXPECT_FALSE(ValidateBarrierCurve("x", c).ok());
  c = kSanafeProfile.barrier;
  c.points[1].ns = {-1.0};
  EXPECT_FALSE(ValidateBarrierCurve("x", c).ok());
}

TEST(MeshRouteTest, DimensionOrderedHops) {
  const EnergyProfile& d = kDavies2018Profile;
  // 3 E-W hops + 2 N-S hops: 3 * 3.0 + 2 * 4.0 = 17 pJ; 3 * 4.1 + 2 * 6.5 = 25.3 ns.
  const EventCost c = MeshRouteCost(d, 3, -2);
  EXPECT_NEAR(c.energy_pj.value, 17.0, 1e-12);
  EXPECT_NEAR(c.time_ns.value, 25.3, 1e-12);
  const EventCost local = MeshRouteCost(d, 0, 0);
  EXPECT_DOUBLE_EQ(local.energy_pj.value, 1.7);
  EXPECT_DOUBLE_EQ(local.time_ns.value, 2.1);
  const EventCost ns = MeshRouteCost(kSanafeProfile, 0, 1);
  EXPECT_DOUBLE_EQ(ns.energy_pj.value, 4.2);
  EXPECT_DOUBLE_EQ(ns.time_ns.value, 6.5);
}

TEST(UnitsTest, StrongTypesAddAndScale) {
  constexpr Picojoules e = Picojoules{1.5} + Picojoules{2.0} * 2.0;
  static_assert(e.value == 5.5);
  constexpr Nanoseconds t = 3.0 * Nanoseconds{2.0};
  static_assert(t.value == 6.0);
  EXPECT_LT(Picojoules{1.0}, Picojoules{2.0});
}

TEST(BoardProfileTest, KapohoBayStaticPower) {
  const StatusOr<const BoardProfile*> r = FindBoardProfile("kapoho_bay");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ((*r)->chips, 2);
  EXPECT_DOUBLE_EQ((*r)->static_power_w.value, 1.087);
  EXPECT_NE((*r)->source.find("assumption"), std::string_view::npos);
  EXPECT_GT((*r)->inter_chip_hop_pj.value, 0.0);
  EXPECT_GT((*r)->inter_chip_hop_ns.value, 0.0);
  const StatusOr<const BoardProfile*> n = FindBoardProfile("nahuku32");
  ASSERT_TRUE(n.ok());
  EXPECT_EQ((*n)->chips, 32);
  EXPECT_DOUBLE_EQ((*n)->static_power_w.value, 3.34);
  const StatusOr<const BoardProfile*> bad = FindBoardProfile("pohoiki");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kNotFound);
  EXPECT_NE(bad.status().message().find("kapoho_bay, nahuku32"), std::string::npos);
}

}  // namespace
}  // namespace sddpg::loihi
