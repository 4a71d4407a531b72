// The third-party reference sets the suite reads (../shared/reference/): each
// one is present and non-empty. In CI a missing set fails here, by name, even
// if no other test of it ran; on a developer's machine it is a skip.
#include <cstdint>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "test_util.h"

namespace sddpg {
namespace {

void ExpectNonEmptyFile(const std::string& path) {
  SCOPED_TRACE(path);
  ASSERT_TRUE(std::filesystem::is_regular_file(path));
  EXPECT_GT(std::filesystem::file_size(path), std::uintmax_t{0});
}

TEST(ReferenceDataTest, SddpgSetIsPresent) {
  SDDPG_REQUIRE_REFERENCE(testing::ReferencePath(""));
  for (const char* file : {"sddpg_bw_5_weights.p", "sddpg_bw_5_bias.p", "ddpg.pt",
                           "ddpg_poisson.pt", "training_worlds.world"}) {
    SDDPG_REQUIRE_REFERENCE(testing::ReferencePath(file));
    ExpectNonEmptyFile(testing::ReferencePath(file));
  }
}

TEST(ReferenceDataTest, NirSetIsPresent) {
  SDDPG_REQUIRE_REFERENCE(testing::SharedReferencePath("nir"));
  for (const char* file :
       {"nir/README.md", "nir/lif_norse.nir", "nir/lif_rockpool.nir", "nir/cnn_sinabs.nir",
        "nir/braille_noDelay_bias_zero.nir", "nir/braille_noDelay_noBias_subtract.nir"}) {
    SDDPG_REQUIRE_REFERENCE(testing::SharedReferencePath(file));
    ExpectNonEmptyFile(testing::SharedReferencePath(file));
  }
}

TEST(ReferenceDataTest, GoldenSetIsPresent) {
  SDDPG_REQUIRE_REFERENCE(testing::SharedReferencePath("golden"));
  for (const char* file :
       {"golden/README.md", "golden/nengo_loihi_cases.csv", "golden/lava_bitacc_cases.csv",
        "golden/weights_cases.csv", "golden/weights_sum_cases.csv", "golden/cases_index.csv"}) {
    SDDPG_REQUIRE_REFERENCE(testing::SharedReferencePath(file));
    ExpectNonEmptyFile(testing::SharedReferencePath(file));
  }
}

}  // namespace
}  // namespace sddpg
