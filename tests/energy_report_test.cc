// Energy report: counters x profile, checked against sums done by hand with
// the Table 2 / SANA-FE numbers quoted in LOIHI.md.
#include "sddpg/runtime/energy_report.h"
#include "status_matchers.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace sddpg::runtime {
namespace {

using ::sddpg::testing::HasSubstr;

CoreCounters HandCore() {
  CoreCounters c;
  c.core_id = 7;
  c[Counter::kSynapticOps] = 1000;
  c[Counter::kCompartmentUpdatesActive] = 10;
  c[Counter::kCompartmentUpdatesInactive] = 20;
  c[Counter::kSpikesOut] = 5;
  c[Counter::kMessagesOut] = 7;
  c[Counter::kMessagesIn] = 3;
  c[Counter::kHopsEastWest] = 4;
  c[Counter::kHopsNorthSouth] = 2;
  c[Counter::kHopsInterChip] = 1;
  c[Counter::kMessagesWithinTile] = 3;
  c[Counter::kBarrierSyncs] = 10;
  c[Counter::kHostSpikesIn] = 9;        // host work: not charged here
  c[Counter::kCompartmentsReset] = 11;  // host work: not charged here
  return c;
}

TEST(EnergyReportTest, Davies2018HandCase) {
  const EnergyBreakdown e =
      ComputeCoreEnergy(HandCore(), loihi::kDavies2018Profile, loihi::kKapohoBayBoard);
  // 1000 x 23.6
  EXPECT_NEAR(e.synaptic_ops_pj.value, 23600.0, 1e-9);
  // 10 x 81 + 20 x 52 = 810 + 1040
  EXPECT_NEAR(e.compartment_updates_pj.value, 1850.0, 1e-9);
  // spike/message costs are 0 in Table 2; 3 x 1.7 + 4 x 3.0 + 2 x 4.0 + 1 x 40
  // (Kapoho Bay's assumed inter-chip hop) = 5.1 + 12 + 8 + 40
  EXPECT_NEAR(e.spike_routing_pj.value, 65.1, 1e-9);
  EXPECT_EQ(e.barrier_pj.value, 0.0);
  EXPECT_NEAR(e.total_pj().value, 25515.1, 1e-9);
}

TEST(EnergyReportTest, SanafeHandCase) {
  const EnergyBreakdown e =
      ComputeCoreEnergy(HandCore(), loihi::kSanafeProfile, loihi::kKapohoBayBoard);
  EXPECT_NEAR(e.synaptic_ops_pj.value, 35500.0, 1e-9);  // 1000 x 35.5
  // active = access 51.2 + update 21.6 = 72.8; inactive = 51.2
  EXPECT_NEAR(e.compartment_updates_pj.value, 728.0 + 1024.0, 1e-9);
  // 5 x 69.3 + 7 x 111 + 3 x 0 (message in) + 3 x 0 (within tile)
  // + 4 x 3.0 + 2 x 4.2 + 1 x 40 = 346.5 + 777 + 12 + 8.4 + 40
  EXPECT_NEAR(e.spike_routing_pj.value, 1183.9, 1e-9);
  EXPECT_EQ(e.barrier_pj.value, 0.0);
}

TEST(EnergyReportTest, SparseSynapticOpsPriceTheirOwnCost) {
  // 400 of the 1000 synaptic ops read sparse lists: sanafe 600 x 35.5 +
  // 400 x 33.6 = 21300 + 13440 = 34740 pJ; davies2018 one cost, 1000 x 23.6.
  CoreCounters c = HandCore();
  c[Counter::kSynapticOpsSparse] = 400;
  EXPECT_NEAR(
      ComputeCoreEnergy(c, loihi::kSanafeProfile, loihi::kKapohoBayBoard).synaptic_ops_pj.value,
      34740.0, 1e-9);
  EXPECT_NEAR(
      ComputeCoreEnergy(c, loihi::kDavies2018Profile, loihi::kKapohoBayBoard).synaptic_ops_pj.value,
      23600.0, 1e-9);
  // All sparse: 1000 x 33.6.
  c[Counter::kSynapticOpsSparse] = 1000;
  EXPECT_NEAR(
      ComputeCoreEnergy(c, loihi::kSanafeProfile, loihi::kKapohoBayBoard).synaptic_ops_pj.value,
      33600.0, 1e-9);
}

TEST(EnergyReportTest, ReportSumsCoresAndSaysItIsModelled) {
  CoreCounters a = HandCore();
  CoreCounters b;
  b.core_id = 9;
  b[Counter::kSynapticOps] = 10;              // 236 pJ
  b[Counter::kCompartmentUpdatesActive] = 1;  // 81 pJ
  const std::vector<CoreCounters> cores = {a, b};
  const EnergyReport r =
      ComputeEnergyReport(cores, loihi::kDavies2018Profile, loihi::kKapohoBayBoard);
  EXPECT_EQ(r.profile_name, "davies2018");
  EXPECT_EQ(r.board_name, "kapoho_bay");
  EXPECT_EQ(r.basis, "modelled (profile davies2018, board kapoho_bay)");
  ASSERT_EQ(r.per_core.size(), 2u);
  EXPECT_EQ(r.per_core[0].core_id, 7u);
  EXPECT_EQ(r.per_core[1].core_id, 9u);
  EXPECT_NEAR(r.per_core[1].energy.total_pj().value, 317.0, 1e-9);
  EXPECT_NEAR(r.total.synaptic_ops_pj.value, 23836.0, 1e-9);
  EXPECT_NEAR(r.total.compartment_updates_pj.value, 1931.0, 1e-9);
  EXPECT_NEAR(r.total.total_pj().value, 25515.1 + 317.0, 1e-9);
  EXPECT_TRUE(HasSubstr(r.barrier_note, "113..465 ns"));
  EXPECT_TRUE(HasSubstr(r.barrier_note, "no energy"));
  EXPECT_TRUE(HasSubstr(r.inter_chip_note, "1 inter-chip hops"));
  EXPECT_TRUE(HasSubstr(r.inter_chip_note, "assumption"));

  const std::string text = FormatEnergyReport(r);
  // 25832.1 pJ = 0.0258321 uJ
  EXPECT_TRUE(HasSubstr(text, "0.025832 uJ"));
  std::size_t lines_with_values = 0;
  std::size_t pos = 0;
  while ((pos = text.find(" uJ  ", pos)) != std::string::npos) {
    const std::size_t eol = text.find('\n', pos);
    EXPECT_TRUE(HasSubstr(text.substr(pos, eol - pos), r.basis));
    ++lines_with_values;
    pos = eol;
  }
  EXPECT_EQ(lines_with_values, 7u);  // 5 categories + 2 cores
}

TEST(EnergyReportTest, NoInterChipNoteWithoutInterChipHops) {
  CoreCounters c;
  c[Counter::kSynapticOps] = 1;
  const std::vector<CoreCounters> cores = {c};
  const EnergyReport r = ComputeEnergyReport(cores, loihi::kSanafeProfile, loihi::kNahuku32Board);
  EXPECT_TRUE(r.inter_chip_note.empty());
  EXPECT_TRUE(HasSubstr(r.barrier_note, "steps {1: 600, 2: 1000, 4: 1400, 29: 1800} ns"));
  EXPECT_EQ(r.basis, "modelled (profile sanafe, board nahuku32)");
}

TEST(EnergyReportTest, StaticEnergyIsPowerTimesTime) {
  // 1.087 W for 1 ms = 1.087 mJ = 1.087e9 pJ = 1087 uJ.
  const loihi::Picojoules e = StaticEnergy(loihi::kKapohoBayBoard, {1e6});
  EXPECT_NEAR(e.value, 1.087e9, 1e-3);
  EXPECT_NEAR(ToMicrojoules(e), 1087.0, 1e-9);
}

}  // namespace
}  // namespace sddpg::runtime
