#include "sddpg/runtime/engine.h"

#include <algorithm>
#include <cassert>
#include <cstdint>
#include <memory>
#include <utility>

#include "engine_state.h"
#include "thread_team.h"

// The public API over the prepared state: Create (the planner does the work,
// delivery_planner.cc), host input, outputs, resets and counters. The step
// itself is in engine_step.cc, the delivery kernels in kernels/.

namespace sddpg::runtime {

using engine_internal::CoreSlice;

StatusOr<Engine> Engine::Create(const ir::Program& program, const EngineOptions& options) {
  auto impl = std::make_unique<Impl>();
  impl->delays_supported = true;
  impl->compact_sparse = true;
  RETURN_IF_ERROR(impl->Build(program, options));
  return Engine(std::move(impl));
}

Engine::Impl::~Impl() {
  // command is empty when Create failed before the exchange was planned:
  // the other ranks then fail their own Create the same way.
  if (ranks > 1 && rank == 0 && !finished && !command.empty()) {
    BroadcastCommand(engine_internal::Command::kFinish);
  }
}

void Engine::Impl::ResetLocalState() {
  Impl& e = *this;
  std::fill(e.u.begin(), e.u.end(), 0);
  std::fill(e.v.begin(), e.v.end(), 0);
  std::fill(e.refractory.begin(), e.refractory.end(), 0);
  std::fill(e.q.begin(), e.q.end(), 0);
  std::fill(e.last_spike_step.begin(), e.last_spike_step.end(), 0);
  std::fill(e.last_output.begin(), e.last_output.end(), 0);
  for (engine_internal::WorkerState& w : e.workers) {
    for (auto& sizes : w.out_size) std::fill(sizes.begin(), sizes.end(), 0);
    std::fill(w.layer_counts.begin(), w.layer_counts.end(), 0);
    w.n_spikes = 0;
    w.n_filed = 0;
    w.n_sparse_filed = 0;
  }
  std::fill(e.inbox_count.begin(), e.inbox_count.end(), 0);
  e.host_size = 0;
  e.host_pending_size = 0;
  e.resets_size = 0;
  e.spikes_size = 0;
  e.step = 0;
  std::fill(e.quiet.begin(), e.quiet.end(), 0);
  std::fill(e.touched.begin(), e.touched.end(), 0);
  // Messages filed at the last emit phase, not yet delivered.
  std::fill(e.group_count.begin(), e.group_count.end(), 0);
  std::fill(e.group_pending.begin(), e.group_pending.end(), engine_internal::GroupCounts{});
  std::fill(e.delay_ring.begin(), e.delay_ring.end(), 0);
  std::fill(e.pending_until.begin(), e.pending_until.end(), 0);
  std::fill(e.output_counts.begin(), e.output_counts.end(), 0);
  std::fill(e.layer_counts.begin(), e.layer_counts.end(), 0);
  for (CoreCounters& c : e.counters) c.value.fill(0);
}

Engine::Engine(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Engine::Engine(Engine&&) noexcept = default;
Engine& Engine::operator=(Engine&&) noexcept = default;
Engine::~Engine() = default;

Status Engine::SendInput(std::uint32_t input_index) {
  Impl& e = *impl_;
  if (input_index >= e.num_inputs) {
    return InvalidArgumentError(
        Cat("SendInput: input ", input_index, " >= num_inputs (", e.num_inputs, ")"));
  }
  const std::uint32_t first = e.input_offset[input_index];
  const std::uint32_t n = e.input_offset[input_index + 1] - first;
  if (e.host_size + n > e.host.size()) return e.HostFull(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::uint32_t a = e.input_axon[first + i];
    e.host[e.host_size++] = a;
    e.counters[e.axon_core[a]][Counter::kHostSpikesIn] += 1;
  }
  return OkStatus();
}

Status Engine::SendHostSpike(std::uint32_t core_id, std::uint32_t axon) {
  return impl_->QueueHost(core_id, axon, "SendHostSpike");
}

Status Engine::SendToAxon(std::uint32_t chip, std::uint32_t core_id, std::uint32_t axon) {
  const CoreSlice* core = impl_->FindCore(core_id);
  if (core != nullptr && static_cast<int>(chip) != core->location.chip) {
    return InvalidArgumentError(
        Cat("SendToAxon: chip ", chip, " but core ", core_id, " is on chip ", core->location.chip));
  }
  return impl_->QueueHost(core_id, axon, "SendToAxon");
}

void Engine::Step() { impl_->Step(); }
std::uint32_t Engine::current_step() const { return impl_->step; }

std::span<const std::uint64_t> Engine::output_spike_counts() const { return impl_->output_counts; }
std::span<const std::uint8_t> Engine::last_step_output_spikes() const { return impl_->last_output; }
void Engine::ClearOutputCounts() {
  std::fill(impl_->output_counts.begin(), impl_->output_counts.end(), 0);
}

std::span<const std::uint64_t> Engine::layer_spike_counts() const {
  return std::span<const std::uint64_t>(impl_->layer_counts).first(impl_->num_layers);
}
void Engine::ClearLayerCounts() {
  std::fill(impl_->layer_counts.begin(), impl_->layer_counts.end(), 0);
}

std::span<const std::uint32_t> Engine::last_step_spikes() const {
  return std::span<const std::uint32_t>(impl_->spikes).first(impl_->spikes_size);
}

CompartmentAddress Engine::Address(std::uint32_t global_compartment) const {
  const auto& cores = impl_->cores;
  assert(global_compartment < num_compartments());
  // The last core whose range starts at or before the index (empty cores
  // share a start with the next one, hence the loop over ties).
  auto it = std::upper_bound(cores.begin(), cores.end(), global_compartment,
                             [](std::uint32_t g, const CoreSlice& c) { return g < c.comp_begin; });
  while (it != cores.begin()) {
    --it;
    if (global_compartment < it->comp_end) return {it->id, global_compartment - it->comp_begin};
  }
  return {};
}

Status Engine::ResetCompartments(std::uint32_t core_id, std::uint32_t first, std::uint32_t count) {
  Impl& e = *impl_;
  const CoreSlice* core = e.FindCore(core_id);
  if (core == nullptr) {
    return InvalidArgumentError(Cat("ResetCompartments: core ", core_id, " does not exist"));
  }
  const std::uint32_t n = core->comp_end - core->comp_begin;
  if (std::uint64_t{first} + count > n) {
    return InvalidArgumentError(Cat("ResetCompartments: compartments ", first, "+", count,
                                    " not within core ", core_id, "'s ", n, " compartments"));
  }
  const auto k = static_cast<std::uint32_t>(core - e.cores.data());
  if (!e.owns_core(k)) {
    // Another rank steps this core: it applies the reset before its next
    // delivery. The state here is not that core's, but is kept consistent.
    if (e.resets_size + 3 > e.resets.size()) {
      return ResourceExhaustedError(Cat("ResetCompartments: more than ", e.resets.size() / 3,
                                        " resets of other ranks' cores queued before one step"));
    }
    e.resets[e.resets_size++] = k;
    e.resets[e.resets_size++] = first;
    e.resets[e.resets_size++] = count;
  }
  const std::uint32_t b = core->comp_begin + first;
  std::fill_n(e.u.begin() + b, count, 0);
  std::fill_n(e.v.begin() + b, count, 0);
  std::fill_n(e.refractory.begin() + b, count, 0);
  e.ClearDelayRing(k, first, count);
  e.counters[static_cast<std::size_t>(core - e.cores.data())][Counter::kCompartmentsReset] += count;
  return OkStatus();
}

void Engine::ResetState() {
  if (impl_->ranks > 1) impl_->BroadcastCommand(engine_internal::Command::kResetState);
  impl_->ResetLocalState();
}

StatusOr<loihi::CompartmentState> Engine::compartment_state(std::uint32_t core_id,
                                                            std::uint32_t compartment) const {
  const CoreSlice* core = impl_->FindCore(core_id);
  if (core == nullptr) {
    return InvalidArgumentError(Cat("compartment_state: core ", core_id, " does not exist"));
  }
  if (compartment >= core->comp_end - core->comp_begin) {
    return InvalidArgumentError(Cat("compartment_state: compartment ", compartment, " >= core ",
                                    core_id, "'s ", core->comp_end - core->comp_begin,
                                    " compartments"));
  }
  if (!impl_->owns_core(static_cast<std::uint32_t>(core - impl_->cores.data()))) {
    return InvalidArgumentError(
        Cat("compartment_state: core ", core_id, " is stepped by another rank"));
  }
  const std::uint32_t g = core->comp_begin + compartment;
  return loihi::CompartmentState{impl_->u[g], impl_->v[g], impl_->refractory[g]};
}

std::span<const CoreCounters> Engine::counters() const { return impl_->counters; }
void Engine::ResetCounters() {
  if (impl_->ranks > 1) impl_->BroadcastCommand(engine_internal::Command::kResetCounters);
  for (CoreCounters& c : impl_->counters) c.value.fill(0);
}

std::uint32_t Engine::num_cores() const { return static_cast<std::uint32_t>(impl_->cores.size()); }
std::uint32_t Engine::num_compartments() const {
  return static_cast<std::uint32_t>(impl_->u.size());
}
std::uint32_t Engine::num_inputs() const { return impl_->num_inputs; }
std::uint32_t Engine::num_outputs() const { return impl_->num_outputs; }
std::uint32_t Engine::num_layers() const { return impl_->num_layers; }
std::uint32_t Engine::tiles_in_use() const { return impl_->tiles_in_use; }

std::size_t Engine::memory_bytes() const {
  const Impl& e = *impl_;
  auto b = [](const auto& vec) { return vec.capacity() * sizeof(vec[0]); };
  std::size_t distribution = b(e.share_begin) + b(e.core_share) + b(e.vm_share) + b(e.workers) +
                             b(e.send_buf) + b(e.recv_buf) + b(e.inbox_offset) + b(e.inbox_count) +
                             b(e.gather_spikes) + b(e.counter_send) + b(e.counter_recv) +
                             b(e.command) + b(e.resets);
  for (const engine_internal::WorkerState& w : e.workers) {
    distribution += b(w.out[0]) + b(w.out[1]) + b(w.out_size[0]) + b(w.out_size[1]) +
                    b(w.dst_offset) + b(w.active) + b(w.rows) + b(w.layer_counts) +
                    b(w.sparse_jobs) + b(w.sparse_blocked) + b(w.sparse_core_fill);
  }
  return sizeof(Impl) + b(e.cores) + b(e.id_to_index) + b(e.u) + b(e.v) + b(e.refractory) + b(e.q) +
         b(e.spiked) + b(e.runs) + b(e.emit) + b(e.layer_slot) + b(e.last_spike_step) +
         b(e.profiles) + b(e.out_target) + b(e.syn_offset) + b(e.axon_group) + b(e.dense_row) +
         b(e.axon_ops) + b(e.axon_sparse_ops) + b(e.axon_core) + b(e.weight) + b(e.target) +
         b(e.sparse_synapse) + b(e.sparse_target_bits) + b(e.dense_weight) + b(e.dense_weight8) +
         b(e.groups) + b(e.group_count) + b(e.bucket_begin) + b(e.vm_offset) + b(e.vms) +
         b(e.bucket) + b(e.input_offset) + b(e.input_axon) + b(e.output_compartment) + b(e.host) +
         b(e.host_pending) + b(e.spikes) + b(e.output_counts) + b(e.last_output) +
         b(e.layer_counts) + b(e.counters) + b(e.quiet) + b(e.touched) + b(e.syn_delay) +
         b(e.ring_slots) + b(e.ring_base) + b(e.pending_until) + b(e.delay_ring) + b(e.emit_runs) +
         b(e.core_run_begin) + b(e.run_groups) + b(e.run_rows) + b(e.run_messages) + b(e.run_ops) +
         b(e.run_sparse_ops) + b(e.run_emit[0]) * 5 + b(e.group_pending) + b(e.sparse_spikes) +
         distribution;
}

}  // namespace sddpg::runtime
