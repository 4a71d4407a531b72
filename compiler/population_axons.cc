#include "population_axons.h"

#include <algorithm>
#include <cstddef>
#include <string>
#include <unordered_map>

#include "layout.h"
#include "sddpg/loihi_model/synapse_memory.h"

namespace sddpg::compiler {
namespace {

constexpr int kWeightBits = 8;

}  // namespace

SourceIndex IndexSources(const ir::QuantizedLayer& layer) {
  const int inputs = layer.report.inputs;
  const int outputs = layer.report.outputs;
  SourceIndex index;
  index.offset.assign(static_cast<std::size_t>(inputs) + 1, 0);
  for (int n = 0; n < outputs; ++n) {
    const std::int32_t* row = layer.weights.data() + static_cast<std::size_t>(n) * inputs;
    for (int s = 0; s < inputs; ++s) index.offset[s + 1] += row[s] != 0;
  }
  for (int s = 0; s < inputs; ++s) index.offset[s + 1] += index.offset[s];
  index.target.resize(index.offset.back());
  index.weight.resize(index.offset.back());
  std::vector<std::uint32_t> fill(index.offset.begin(), index.offset.end() - 1);
  for (int n = 0; n < outputs; ++n) {  // ascending n: every source's targets come out sorted
    const std::int32_t* row = layer.weights.data() + static_cast<std::size_t>(n) * inputs;
    for (int s = 0; s < inputs; ++s) {
      if (row[s] == 0) continue;
      index.target[fill[s]] = n;
      index.weight[fill[s]] = row[s];
      ++fill[s];
    }
  }
  return index;
}

SharedSlice BuildSharedSlice(const ir::QuantizedLayer& layer, const SourceIndex& index, int atoms,
                             bool sign_split, int first, int count,
                             const SynapseEncodingChoice* discrete_encoding) {
  SharedSlice slice;
  const int positions = layer.report.inputs / atoms;
  const int groups = sign_split ? 2 : 1;
  // Per atom: the [begin, end) of its source's entries inside the slice.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> range(static_cast<std::size_t>(atoms));
  std::unordered_map<std::string, int> table_of;
  std::string key;
  std::vector<loihi::PopulationRowShape> shapes;
  for (int p = 0; p < positions; ++p) {
    bool any = false;
    for (int a = 0; a < atoms; ++a) {
      const int s = a * positions + p;
      const auto* begin = index.target.data() + index.offset[s];
      const auto* end = index.target.data() + index.offset[s + 1];
      const auto* lo = std::lower_bound(begin, end, first);
      const auto* hi = std::lower_bound(lo, end, first + count);
      range[a] = {static_cast<std::uint32_t>(lo - index.target.data()),
                  static_cast<std::uint32_t>(hi - index.target.data())};
      any = any || lo != hi;
    }
    if (!any) continue;
    for (int g = 0; g < groups; ++g) {
      // Which weights belong to this group: split puts w > 0 on the
      // excitatory table and w < 0 on the inhibitory one, as ListsInto does.
      const auto member = [&](std::int32_t w) { return !sign_split || (g == 0 ? w > 0 : w < 0); };
      int base = count;
      for (int a = 0; a < atoms; ++a) {
        for (std::uint32_t e = range[a].first; e < range[a].second; ++e) {
          if (member(index.weight[e])) {
            base = std::min(base, index.target[e] - first);
            break;  // targets ascend: the first member is the lowest
          }
        }
      }
      if (base == count) continue;  // no weight of this sign reaches the slice
      key.clear();
      key.push_back(static_cast<char>(g));
      // Each row as its length, then (index, weight) pairs: equal keys are
      // equal tables.
      for (int a = 0; a < atoms; ++a) {
        std::int32_t length = 0;
        for (std::uint32_t e = range[a].first; e < range[a].second; ++e) {
          length += member(index.weight[e]) ? 1 : 0;
        }
        key.append(reinterpret_cast<const char*>(&length), sizeof(length));
        for (std::uint32_t e = range[a].first; e < range[a].second; ++e) {
          const std::int32_t w = index.weight[e];
          if (!member(w)) continue;
          const std::int32_t rel = index.target[e] - first - base;
          key.append(reinterpret_cast<const char*>(&rel), sizeof(rel));
          key.append(reinterpret_cast<const char*>(&w), sizeof(w));
        }
      }
      const auto [it, added] = table_of.try_emplace(key, static_cast<int>(slice.tables.size()));
      if (added) {
        SharedTable table;
        table.sign = !sign_split
                         ? loihi::SignMode::kMixed
                         : (g == 0 ? loihi::SignMode::kExcitatory : loihi::SignMode::kInhibitory);
        table.rows.resize(static_cast<std::size_t>(atoms));
        shapes.assign(static_cast<std::size_t>(atoms), {});
        for (int a = 0; a < atoms; ++a) {
          SharedRow& row = table.rows[static_cast<std::size_t>(a)];
          for (std::uint32_t e = range[a].first; e < range[a].second; ++e) {
            if (!member(index.weight[e])) continue;
            row.index.push_back(static_cast<std::uint16_t>(index.target[e] - first - base));
            row.weight.push_back(index.weight[e]);
          }
          shapes[static_cast<std::size_t>(a)] = {static_cast<std::int64_t>(row.index.size()),
                                                 row.index.empty() ? 0 : row.index.back()};
          slice.entries += static_cast<std::int64_t>(row.index.size());
        }
        // Indices are < 1024 (a core's compartments), so the bits exist.
        table.bits = *loihi::PopulationTableBits(shapes, kWeightBits);
        slice.table_bits += table.bits;
        slice.tables.push_back(std::move(table));
      }
      slice.axons.push_back({it->second, p, base});
    }
  }
  if (discrete_encoding != nullptr) {
    // The folded program's lists for the same targets: one per (source, sign
    // group), encoded as Network::CostOf would.
    for (int s = 0; s < layer.report.inputs; ++s) {
      const auto* begin = index.target.data() + index.offset[s];
      const auto* end = index.target.data() + index.offset[s + 1];
      const auto* lo = std::lower_bound(begin, end, first);
      const auto* hi = std::lower_bound(lo, end, first + count);
      for (int g = 0; g < groups; ++g) {
        std::int64_t entries = 0;
        int front = -1, back = -1;
        for (const auto* t = lo; t != hi; ++t) {
          const std::int32_t w = index.weight[static_cast<std::size_t>(t - index.target.data())];
          if (sign_split && (g == 0 ? w <= 0 : w >= 0)) continue;
          if (front < 0) front = *t;
          back = *t;
          ++entries;
        }
        if (entries == 0) continue;
        slice.discrete_axons += 1;
        slice.discrete_bits += EncodeList(entries, back - front, *discrete_encoding).bits;
      }
    }
  }
  return slice;
}

}  // namespace sddpg::compiler
