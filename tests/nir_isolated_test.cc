// ReadNirModel's isolated parse: the model comes back from the child exactly,
// errors keep their code and message, and a child over its limits becomes
// one ResourceExhausted error instead of taking the caller down.
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/formats/nir.h"
#include "status_matchers.h"

namespace sddpg::formats {
namespace {

ir::SanModel SmallRecurrentModel() {
  ir::SanModel m;
  m.num_inputs = 3;
  m.timesteps = 7;
  m.provenance.source_files = {"small.p", "small_bias.p"};
  m.provenance.format = "test";
  for (int k = 0; k < 2; ++k) {
    ir::SanLayer l;
    l.dense.name = "fc" + std::to_string(k + 1);
    l.dense.inputs = k == 0 ? 3 : 4;
    l.dense.outputs = k == 0 ? 4 : 2;
    for (int i = 0; i < l.dense.inputs * l.dense.outputs; ++i) {
      l.dense.weights.push_back(0.01f * static_cast<float>(i) - 0.1f);
    }
    l.dense.bias.assign(l.dense.outputs, 0.125f * static_cast<float>(k + 1));
    if (k == 0) {
      ir::DenseLayer rec;
      rec.name = "fc1_rec";
      rec.inputs = rec.outputs = 4;
      rec.weights.assign(16, -0.03125f);
      l.recurrent = rec;
    }
    m.layers.push_back(l);
  }
  return m;
}

TEST(NirIsolatedTest, TheChildReturnsTheSameModelAsADirectParse) {
  auto bytes = SerializeNirModel(SmallRecurrentModel());
  ASSERT_OK(bytes.status());
  auto direct = ParseNirModel(*bytes, "small.nir");
  auto isolated = ParseNirModelIsolated(*bytes, "small.nir");
  ASSERT_OK(direct.status());
  ASSERT_OK(isolated.status());
  ASSERT_EQ(isolated->layers.size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(isolated->layers[k].dense.weights, direct->layers[k].dense.weights);
    EXPECT_EQ(isolated->layers[k].dense.bias, direct->layers[k].dense.bias);
    EXPECT_EQ(isolated->layers[k].dense.name, direct->layers[k].dense.name);
    EXPECT_EQ(isolated->layers[k].neuron.current_decay, direct->layers[k].neuron.current_decay);
    EXPECT_EQ(isolated->layers[k].neuron.voltage_decay, direct->layers[k].neuron.voltage_decay);
    EXPECT_EQ(isolated->layers[k].neuron.threshold, direct->layers[k].neuron.threshold);
    EXPECT_EQ(isolated->layers[k].recurrent.has_value(), k == 0);
  }
  EXPECT_EQ(isolated->layers[0].recurrent->weights, direct->layers[0].recurrent->weights);
  EXPECT_EQ(isolated->provenance.conversions, direct->provenance.conversions);
  EXPECT_EQ(isolated->timesteps, direct->timesteps);
}

TEST(NirIsolatedTest, ErrorsKeepTheirCodeAndMessage) {
  const std::vector<std::uint8_t> garbage(2048, 0x5a);
  const Status direct = ParseNirModel(garbage, "junk.nir").status();
  const Status isolated = ParseNirModelIsolated(garbage, "junk.nir").status();
  ASSERT_FALSE(direct.ok());
  EXPECT_EQ(isolated.code(), direct.code());
  EXPECT_EQ(isolated.message(), direct.message());
}

// A 2048 x 4096 layer: 32 MiB of weights, more than any free heap the child
// inherits, and tens of milliseconds of parsing.
ir::SanModel LargeModel() {
  ir::SanModel m;
  m.num_inputs = 2048;
  ir::SanLayer l;
  l.dense.name = "fc1";
  l.dense.inputs = 2048;
  l.dense.outputs = 4096;
  l.dense.weights.assign(std::size_t{2048} * 4096, 0.25f);
  l.dense.bias.assign(4096, 0.0f);
  m.layers.push_back(std::move(l));
  return m;
}

TEST(NirIsolatedTest, AChildOverItsLimitsIsOneError) {
  auto bytes = SerializeNirModel(LargeModel());
  ASSERT_OK(bytes.status());
#if !defined(__SANITIZE_ADDRESS__)
  // 1 MiB of address space: the 32 MiB weight buffer cannot be mapped, the
  // parse fails inside the child and the caller gets that one error.
  NirImportOptions small_memory;
  small_memory.memory_limit_bytes = 1 << 20;
  const Status memory = ParseNirModelIsolated(*bytes, "large.nir", small_memory).status();
  // Which layer notices first (HDF5's open, its read, or our buffer)
  // decides the code; what matters is one error naming the file.
  EXPECT_FALSE(memory.ok());
  EXPECT_NE(memory.message().find("large.nir"), std::string::npos) << memory.ToString();
#endif
  // No CPU time at all: the kernel stops the child (SIGXCPU) at its first
  // tick, as it would stop an HDF5 loop after cpu_limit_s.
  NirImportOptions no_cpu;
  no_cpu.cpu_limit_s = 0;
  const Status cpu = ParseNirModelIsolated(*bytes, "large.nir", no_cpu).status();
  EXPECT_EQ(cpu.code(), StatusCode::kResourceExhausted) << cpu.ToString();
  EXPECT_NE(cpu.message().find("large.nir: the NIR parser was stopped by signal"),
            std::string::npos)
      << cpu.ToString();
  EXPECT_NE(cpu.message().find("0 s of CPU"), std::string::npos) << cpu.ToString();
}

}  // namespace
}  // namespace sddpg::formats
