// The engine across threads and ranks: how Create shares the cores out
// (partition.h) and sizes every outbox and exchange buffer, the per-step
// spike exchange between ranks, the gather of spikes and counters to rank 0,
// and the command protocol by which rank 0 drives the other ranks' Serve.
// All of it goes through DistributedContext; nothing here calls MPI.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <memory>
#include <numeric>
#include <type_traits>
#include <vector>

#include "engine_state.h"
#include "sddpg/runtime/partition.h"
#include "thread_team.h"

namespace sddpg::runtime {

using engine_internal::Command;
using engine_internal::Idx;
using engine_internal::WorkerState;

namespace {

class LocalContext final : public DistributedContext {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  std::string name() const override { return "local"; }
  void Broadcast(std::span<std::uint32_t>) override {}
  void AllToAll(std::span<const std::uint32_t> send, std::span<std::uint32_t> recv) override {
    recv[0] = send[0];
  }
  void AllToAllV(std::span<const std::uint32_t> send, std::span<const int> send_count,
                 std::span<const int> send_offset, std::span<std::uint32_t> recv,
                 std::span<const int>, std::span<const int> recv_offset) override {
    std::copy_n(send.begin() + send_offset[0], send_count[0], recv.begin() + recv_offset[0]);
  }
  void Gather(std::span<const std::uint32_t> send, std::span<std::uint32_t> recv,
              std::span<const int>, std::span<const int> offset) override {
    std::copy(send.begin(), send.end(), recv.begin() + offset[0]);
  }
  void Gather64(std::span<const std::uint64_t> send, std::span<std::uint64_t> recv,
                std::span<const int>, std::span<const int> offset) override {
    std::copy(send.begin(), send.end(), recv.begin() + offset[0]);
  }
};

// Resets a core of another rank may need between two steps: the epoch
// schedule resets each layer's cores once or twice an epoch.
std::size_t ResetCapacity(std::size_t cores) { return 4 * cores + 64; }

}  // namespace

std::shared_ptr<DistributedContext> MakeLocalContext() { return std::make_shared<LocalContext>(); }

Status Engine::Impl::PartitionShares(const ir::Program& program) {
  context = options.context ? options.context : MakeLocalContext();
  rank = context->rank();
  ranks = context->size();
  const std::uint32_t threads = options.threads;
  if (threads == 0 || threads > 4096) {
    return InvalidArgumentError(Cat("EngineOptions.threads is ", threads, "; expected 1..4096"));
  }
  if (ranks < 1 || rank < 0 || rank >= ranks) {
    return InvalidArgumentError(Cat("distributed context: rank ", rank, " of ", ranks));
  }
  // From the program alone, before any table is built, so that the planner
  // builds the synapse tables of this rank's cores only.
  const std::size_t n_cores = program.cores.size();
  std::vector<std::uint64_t> cost(n_cores);
  std::vector<int> chip(n_cores);
  for (std::size_t k = 0; k < n_cores; ++k) {
    const lnet::CoreT& c = *program.cores[k];
    cost[k] = std::uint64_t{c.num_compartments} + c.synapses.size() / 2 + 1;
    chip[k] = c.location->chip();
  }
  const CorePartition part = PartitionCores(cost, chip, ranks, static_cast<int>(threads));
  whole_chips = part.whole_chips;
  num_shares = static_cast<std::uint32_t>(part.shares());
  share_begin = part.core_begin;
  first_share = static_cast<std::uint32_t>(rank) * threads;
  rank_core_begin = share_begin[first_share];
  rank_core_end = share_begin[first_share + threads];
  core_share.assign(n_cores, 0);
  for (std::uint32_t w = 0; w < num_shares; ++w) {
    for (std::uint32_t k = share_begin[w]; k < share_begin[w + 1]; ++k) core_share[k] = w;
  }
  return OkStatus();
}

void Engine::Impl::DropRemoteRows() {
  if (ranks < 2) return;
  // Only the owner of a group's core adds its rows (engine_step.cc), so the
  // rows of other ranks' groups were needed only to plan the merged rows
  // (every rank plans the same messages: their indices cross ranks).
  constexpr std::uint32_t kNoRowMoved = 0xFFFFFFFFu;
  std::vector<std::uint32_t> moved(dense_weight.size() + 1, kNoRowMoved);
  decltype(dense_weight) kept;
  auto keep = [&](std::uint32_t row, std::uint32_t len) {
    if (moved[row] == kNoRowMoved) {
      moved[row] = static_cast<std::uint32_t>(kept.size());
      kept.insert(kept.end(), dense_weight.begin() + row, dense_weight.begin() + row + len);
    }
    return moved[row];
  };
  for (std::size_t a = 0; a < axon_group.size(); ++a) {
    const std::uint32_t g = axon_group[a];
    if (g >= engine_internal::kDelayedGroup) continue;
    dense_row[a] = owns_core(groups[g].core) ? keep(dense_row[a], groups[g].len) : 0;
  }
  for (EmittedMessage& vm : vms) {
    if (vm.group >= engine_internal::kDelayedGroup) continue;
    vm.row = owns_core(groups[vm.group].core) ? keep(vm.row, groups[vm.group].len) : 0;
  }
  kept.resize(kept.size() + engine_internal::kRowPad, 0);  // row 0 stays readable
  kept.shrink_to_fit();
  dense_weight = std::move(kept);
  // Buckets of other ranks' groups are never filed here.
  std::uint32_t at = 0;
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const std::uint32_t size = bucket_begin[g + 1] - bucket_begin[g];
    bucket_begin[g] = at;
    if (owns_core(groups[g].core)) at += size;
  }
  bucket_begin[groups.size()] = at;
  std::vector<std::uint32_t>(at, 0).swap(bucket);
}

void Engine::Impl::TrimToOwnCores() {
  if (ranks < 2) return;
  const std::size_t n_cores = cores.size();
  const auto axons = static_cast<std::uint32_t>(axon_core.size());
  const auto comps = static_cast<std::uint32_t>(u.size());
  auto axon_of = [&](std::uint32_t k) { return k < n_cores ? cores[k].axon_begin : axons; };
  auto comp_of = [&](std::uint32_t k) { return k < n_cores ? cores[k].comp_begin : comps; };
  auto keep = [](auto& table, std::size_t begin, std::size_t end) {
    std::remove_reference_t<decltype(table)> kept(table.begin() + begin, table.begin() + end);
    table.swap(kept);
  };
  const std::uint32_t a0 = axon_of(rank_core_begin), a1 = axon_of(rank_core_end);
  keep(syn_offset, a0, a1 + 1);
  keep(axon_group, a0, a1);
  keep(dense_row, a0, a1);
  keep(axon_ops, a0, a1);
  keep(axon_sparse_ops, a0, a1);
  axon_base = a0;
  const std::uint32_t c0 = comp_of(rank_core_begin), c1 = comp_of(rank_core_end);
  if (rank == 0) {
    layer_slot.resize(emit.size());
    for (std::size_t c = 0; c < emit.size(); ++c) layer_slot[c] = emit[c].layer_slot;
  }
  keep(emit, c0, c1);
  emit_base = c0;
}

Status Engine::Impl::PlanShares() {
  const std::uint32_t threads = options.threads;
  const std::size_t n_cores = cores.size();
  DropRemoteRows();
  TrimToOwnCores();
  // A dense row is padded to whole vectors past its core's last
  // compartment, and the kernel adds the padding's zeros to the next core's
  // q. Within one thread that changes nothing; across threads it is a
  // read-modify-write of q the next core's thread may be updating. So a
  // group whose padding reaches a core of another share is cut back to its
  // own core (the kernels take any length; the cut entries are zeros).
  for (engine_internal::DeliveryGroup& g : groups) {
    const CoreSlice& own = cores[g.core];
    const std::uint32_t end = g.base + g.len;
    if (end <= own.comp_end) continue;
    for (std::size_t k = g.core + 1; k < n_cores && cores[k].comp_begin < end; ++k) {
      if (core_share[k] != core_share[g.core]) {
        g.len = own.comp_end - g.base;
        break;
      }
    }
  }
  if (num_shares > 1) {
    vm_share.resize(vms.size());
    for (std::size_t i = 0; i < vms.size(); ++i) vm_share[i] = core_share[vms[i].core];
  }

  // Messages a share can emit to each share in one step: every emitted
  // message of its compartments once.
  const std::size_t S = num_shares;
  std::vector<std::uint64_t> cap(S * S, 0);
  for (std::size_t k = 0; k < n_cores; ++k) {
    const std::size_t src = core_share[k];
    for (std::uint32_t c = cores[k].comp_begin; c < cores[k].comp_end; ++c) {
      for (std::uint32_t i = vm_offset[c]; i < vm_offset[c + 1]; ++i) {
        cap[src * S + (S == 1 ? 0 : vm_share[i])] += 1;
      }
    }
  }
  const auto total_comp = static_cast<std::uint32_t>(u.size());
  auto comp_of = [&](std::uint32_t k) { return k < n_cores ? cores[k].comp_begin : total_comp; };
  workers.resize(threads);
  for (std::uint32_t t = 0; t < threads; ++t) {
    WorkerState& w = workers[t];
    w.share = first_share + t;
    w.core_begin = share_begin[w.share];
    w.core_end = share_begin[w.share + 1];
    w.comp_begin = comp_of(w.core_begin);
    w.comp_end = comp_of(w.core_end);
    w.dst_offset.assign(S + 1, 0);
    for (std::size_t d = 0; d < S; ++d)
      w.dst_offset[d + 1] = w.dst_offset[d] + cap[w.share * S + d];
    w.out[0].assign(w.dst_offset[S], 0);
    w.out[1].assign(w.dst_offset[S], 0);
    w.out_size[0].assign(S, 0);
    w.out_size[1].assign(S, 0);
    std::size_t own_groups = 0;
    std::uint32_t widest = 1;
    for (std::size_t g = 0; g < groups.size(); ++g) {
      if (groups[g].core < w.core_begin || groups[g].core >= w.core_end) continue;
      own_groups += 1;
      widest = std::max(widest, bucket_begin[g + 1] - bucket_begin[g]);
    }
    w.active.assign(own_groups, 0);
    w.rows.assign(widest, 0);
    w.layer_counts.assign(layer_counts.size(), 0);
  }

  if (ranks > 1) {
    const auto R = static_cast<std::size_t>(ranks);
    auto rank_cap = [&](std::size_t from, std::size_t to) {
      std::uint64_t n = threads;  // the per-share counts
      for (std::size_t a = from * threads; a < (from + 1) * threads; ++a) {
        for (std::size_t b = to * threads; b < (to + 1) * threads; ++b) n += cap[a * S + b];
      }
      return n;
    };
    send_total.assign(R, 0);
    recv_total.assign(R, 0);
    send_count.assign(R, 0);
    recv_count.assign(R, 0);
    send_offset.assign(R, 0);
    recv_offset.assign(R, 0);
    std::uint64_t send_size = 0, recv_size = 0;
    for (std::size_t r = 0; r < R; ++r) {
      send_offset[r] = static_cast<int>(send_size);
      recv_offset[r] = static_cast<int>(recv_size);
      if (static_cast<int>(r) == rank) continue;
      send_size += rank_cap(static_cast<std::size_t>(rank), r);
      recv_size += rank_cap(r, static_cast<std::size_t>(rank));
    }
    if (send_size > 0x7FFFFFFF || recv_size > 0x7FFFFFFF) {
      return ResourceExhaustedError(Cat("rank ", rank, ": a step could exchange ", send_size, " + ",
                                        recv_size, " messages, over MPI's int counts"));
    }
    send_buf.assign(send_size, 0);
    recv_buf.assign(std::max<std::uint64_t>(recv_size, 1), 0);
    inbox_offset.assign(threads * R, 0);
    inbox_count.assign(threads * R, 0);
    gather_count.assign(R, 1);
    gather_offset.resize(R);
    std::iota(gather_offset.begin(), gather_offset.end(), 0);
    spike_counts.assign(R, 0);
    spike_gather_count.assign(R, 0);
    spike_gather_offset.assign(R, 0);
    gather_spikes.assign(rank == 0 ? total_comp : 0, 0);
    counter_count.assign(R, 0);
    counter_offset.assign(R, 0);
    for (std::size_t r = 0; r < R; ++r) {
      const std::uint32_t b = share_begin[r * threads];
      const std::uint32_t e = share_begin[(r + 1) * threads];
      counter_count[r] = static_cast<int>((e - b) * kNumCounters);
      counter_offset[r] = static_cast<int>(b * kNumCounters);
    }
    counter_send.assign((rank_core_end - rank_core_begin) * kNumCounters, 0);
    counter_recv.assign(rank == 0 ? n_cores * kNumCounters : 0, 0);
    resets.assign(3 * ResetCapacity(n_cores), 0);
    command.assign(3 + host.size() + resets.size(), 0);
  }
  if (threads > 1) {
    team = std::make_unique<ThreadTeam>(threads, [this](std::uint32_t t) { StepShare(t); });
  }

  stats.context = context->name();
  stats.rank = rank;
  stats.ranks = ranks;
  stats.threads = threads;
  stats.whole_chips_per_rank = whole_chips;
  stats.cores_on_this_rank = rank_core_end - rank_core_begin;
  stats.compartments_on_this_rank = comp_of(rank_core_end) - comp_of(rank_core_begin);
  return OkStatus();
}

void Engine::Impl::Exchange() {
  const auto threads = static_cast<std::uint32_t>(workers.size());
  const std::uint32_t next = step & 1;  // what the shares just emitted
  std::uint64_t messages = 0;
  for (int r = 0; r < ranks; ++r) {
    if (r == rank) continue;
    std::uint32_t pos = static_cast<std::uint32_t>(send_offset[r]);
    const std::uint32_t header = pos;
    pos += threads;
    for (std::uint32_t dt = 0; dt < threads; ++dt) {
      const std::uint32_t d = static_cast<std::uint32_t>(r) * threads + dt;
      std::uint32_t n = 0;
      for (const WorkerState& src : workers) {
        const std::uint32_t m = src.out_size[next][d];
        std::memcpy(send_buf.data() + pos, src.out[next].data() + src.dst_offset[d],
                    m * sizeof(std::uint32_t));
        pos += m;
        n += m;
      }
      send_buf[header + dt] = n;
      messages += n;
    }
    send_total[static_cast<std::size_t>(r)] = pos - static_cast<std::uint32_t>(send_offset[r]);
  }
  context->AllToAll(send_total, recv_total);
  for (int r = 0; r < ranks; ++r) {
    send_count[static_cast<std::size_t>(r)] =
        static_cast<int>(send_total[static_cast<std::size_t>(r)]);
    recv_count[static_cast<std::size_t>(r)] =
        static_cast<int>(recv_total[static_cast<std::size_t>(r)]);
  }
  context->AllToAllV(send_buf, send_count, send_offset, recv_buf, recv_count, recv_offset);
  std::uint64_t bytes = 0;
  for (int r = 0; r < ranks; ++r) {
    const auto rr = static_cast<std::size_t>(r);
    bytes += send_total[rr] * sizeof(std::uint32_t);
    for (std::uint32_t t = 0; t < threads; ++t) inbox_count[t * ranks + rr] = 0;
    if (r == rank) continue;
    const auto header = static_cast<std::uint32_t>(recv_offset[rr]);
    std::uint32_t pos = header + threads;
    for (std::uint32_t t = 0; t < threads; ++t) {
      inbox_offset[t * ranks + rr] = pos;
      inbox_count[t * ranks + rr] = recv_buf[header + t];
      pos += recv_buf[header + t];
    }
  }
  stats.messages_sent += messages;
  stats.exchange_bytes_sent += bytes;
}

void Engine::Impl::GatherToLeader() {
  const auto local_spikes = static_cast<std::uint32_t>(spikes_size);
  context->Gather(std::span<const std::uint32_t>(&local_spikes, 1), spike_counts, gather_count,
                  gather_offset);
  std::vector<int>& count = spike_gather_count;
  std::vector<int>& offset = spike_gather_offset;
  if (rank == 0) {
    int at = 0;
    for (int r = 0; r < ranks; ++r) {
      count[static_cast<std::size_t>(r)] =
          static_cast<int>(spike_counts[static_cast<std::size_t>(r)]);
      offset[static_cast<std::size_t>(r)] = at;
      at += count[static_cast<std::size_t>(r)];
    }
  }
  context->Gather(std::span<const std::uint32_t>(spikes.data(), spikes_size), gather_spikes, count,
                  offset);
  std::uint64_t* cs = counter_send.data();
  for (std::uint32_t k = rank_core_begin; k < rank_core_end; ++k) {
    std::memcpy(cs, counters[k].value.data(), kNumCounters * sizeof(std::uint64_t));
    cs += kNumCounters;
  }
  context->Gather64(counter_send, counter_recv, counter_count, counter_offset);
  stats.gather_bytes_sent +=
      (1 + spikes_size) * sizeof(std::uint32_t) + counter_send.size() * sizeof(std::uint64_t);
  if (rank != 0) return;
  // Rank 0 now sees every core: the other ranks' spikes follow its own in
  // rank order (ascending, as the ranks own ascending core ranges), and
  // their counters replace its stale copies.
  std::size_t n = spikes_size;
  for (int r = 1; r < ranks; ++r) {
    const auto rr = static_cast<std::size_t>(r);
    for (int i = 0; i < count[rr]; ++i) {
      const std::uint32_t c = gather_spikes[static_cast<std::size_t>(offset[rr] + i)];
      spikes[n++] = c;
      last_spike_step[c] = step;
      layer_counts[layer_slot[c]] += 1;
    }
  }
  spikes_size = n;
  for (std::size_t k = rank_core_end; k < cores.size(); ++k) {
    std::memcpy(counters[k].value.data(), counter_recv.data() + k * kNumCounters,
                kNumCounters * sizeof(std::uint64_t));
  }
}

void Engine::Impl::BroadcastCommand(Command op) {
  command[0] = static_cast<std::uint32_t>(op);
  command[1] = op == Command::kStep ? static_cast<std::uint32_t>(host_size) : 0;
  command[2] = op == Command::kStep ? static_cast<std::uint32_t>(resets_size / 3) : 0;
  context->Broadcast(std::span<std::uint32_t>(command.data(), 3));
  if (op != Command::kStep) return;
  const std::size_t payload = host_size + resets_size;
  if (payload == 0) return;
  std::memcpy(command.data() + 3, host.data(), host_size * sizeof(std::uint32_t));
  std::memcpy(command.data() + 3 + host_size, resets.data(), resets_size * sizeof(std::uint32_t));
  context->Broadcast(std::span<std::uint32_t>(command.data() + 3, payload));
  resets_size = 0;
}

void Engine::Impl::ApplyCommandPayload(std::size_t n_host, std::size_t n_resets) {
  const std::uint32_t* p = command.data() + 3;
  for (std::size_t i = 0; i < n_host; ++i) {
    const std::uint32_t a = p[i];
    host[i] = a;
    const std::uint32_t k = axon_core[a];
    if (owns_core(k)) counters[k][Counter::kHostSpikesIn] += 1;
  }
  host_size = n_host;
  p += n_host;
  for (std::size_t i = 0; i < n_resets; ++i, p += 3) {
    const std::uint32_t k = p[0];
    if (!owns_core(k)) continue;
    const std::uint32_t b = cores[k].comp_begin + p[1];
    std::fill_n(u.begin() + b, p[2], 0);
    std::fill_n(v.begin() + b, p[2], 0);
    std::fill_n(refractory.begin() + b, p[2], 0);
    ClearDelayRing(k, p[1], p[2]);
    counters[k][Counter::kCompartmentsReset] += p[2];
  }
}

Status Engine::Serve() {
  Impl& e = *impl_;
  if (e.ranks < 2 || e.rank == 0) {
    return InvalidArgumentError(
        Cat("Engine::Serve is for ranks other than 0 of a multi-rank context (this is rank ",
            e.rank, " of ", e.ranks, ")"));
  }
  for (;;) {
    e.context->Broadcast(std::span<std::uint32_t>(e.command.data(), 3));
    switch (static_cast<Command>(e.command[0])) {
      case Command::kStep: {
        const std::size_t n_host = e.command[1];
        const std::size_t n_resets = e.command[2];
        if (n_host > e.host.size() || 3 * n_resets > e.resets.size()) {
          return InternalError(Cat("rank ", e.rank, ": step command with ", n_host,
                                   " host spikes and ", n_resets, " resets exceeds the queues"));
        }
        if (n_host + 3 * n_resets > 0) {
          e.context->Broadcast(
              std::span<std::uint32_t>(e.command.data() + 3, n_host + 3 * n_resets));
        }
        e.ApplyCommandPayload(n_host, n_resets);
        e.StepBody();
        break;
      }
      case Command::kResetState:
        e.ResetLocalState();
        break;
      case Command::kResetCounters:
        for (CoreCounters& c : e.counters) c.value.fill(0);
        break;
      case Command::kFinish:
        e.finished = true;
        return OkStatus();
      default:
        return InternalError(
            Cat("rank ", e.rank, ": unknown command ", e.command[0], " from rank 0"));
    }
  }
}

void Engine::Finish() {
  Impl& e = *impl_;
  if (e.ranks < 2 || e.rank != 0 || e.finished) return;
  e.BroadcastCommand(Command::kFinish);
  e.finished = true;
}

DistributionStats Engine::distribution() const { return impl_->stats; }

}  // namespace sddpg::runtime
