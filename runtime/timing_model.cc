#include "sddpg/runtime/timing_model.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <tuple>
#include <utility>

namespace sddpg::runtime {
namespace {

constexpr std::size_t Idx(Counter c) { return static_cast<std::size_t>(c); }

void AppendDouble(std::string& out, double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out.append(buf, r.ptr);
}

void AppendField(std::string& out, std::string_view key, double v) {
  out += ' ';
  out += key;
  out += '=';
  AppendDouble(out, v);
}

void AppendField(std::string& out, std::string_view key, std::uint64_t v) {
  out += ' ';
  out += key;
  out += '=';
  out += std::to_string(v);
}

void AppendCores(std::string& out, std::span<const CoreStageTime> cores) {
  for (const CoreStageTime& c : cores) {
    out += " core";
    out += std::to_string(c.core_id);
    out += '=';
    AppendDouble(out, c.input_ns.value);
    out += '/';
    AppendDouble(out, c.update_ns.value);
    out += '/';
    AppendDouble(out, c.output_ns.value);
  }
}

// A deduplicated route between two tiles: links_[link_begin, +link_count)
// in order. A within-tile route uses no link.
struct Route {
  std::uint32_t link_begin = 0;
  std::uint32_t link_count = 0;
  std::uint32_t hops_east_west = 0;
  std::uint32_t hops_north_south = 0;
  std::uint32_t hops_inter_chip = 0;
  bool within_tile = false;
};

constexpr std::uint32_t kNone = 0xFFFFFFFFu;
constexpr std::uint32_t kWithinTile = 0x80000000u;  // an out_route entry that uses no link

// The output axons of one compartment: out_route[out_begin, out_end), and
// what a spike of it adds to the step's message and hop counts.
struct CompRoutes {
  std::uint32_t out_begin = 0;
  std::uint32_t out_end = 0;
  std::uint32_t within_tile = 0;
  std::uint32_t hops_east_west = 0;
  std::uint32_t hops_north_south = 0;
  std::uint32_t hops_inter_chip = 0;
};

// Message `msg` (index in the step's injection order) reaches the router of
// hop msg_hop[msg] of its route at time t: from its core (hop 0) or at the
// end of crossing the previous link. A message has at most one event at a
// time, so (t, msg) orders events totally: earliest first, ties in
// injection order.
struct Event {
  double t;
  std::uint32_t msg;
};
struct Later {
  bool operator()(const Event& a, const Event& b) const {
    return a.t > b.t || (a.t == b.t && a.msg > b.msg);
  }
};

Status CheckLatency(std::string_view profile, std::string_view field, double v) {
  if (std::isfinite(v) && v >= 0.0) return OkStatus();
  return InvalidArgumentError("timing profile '" + std::string(profile) +
                              "': " + std::string(field) + " (" + std::to_string(v) +
                              " ns) must be finite and >= 0");
}

}  // namespace

std::string_view LinkKindName(LinkKind kind) {
  switch (kind) {
    case LinkKind::kEast:
      return "east";
    case LinkKind::kWest:
      return "west";
    case LinkKind::kNorth:
      return "north";
    case LinkKind::kSouth:
      return "south";
    case LinkKind::kInterChip:
      return "inter_chip";
  }
  return "unknown";
}

StatusOr<TimingPerInference> PerInference(const TimingTotals& totals, std::uint64_t inferences) {
  if (inferences == 0) {
    return InvalidArgumentError("PerInference: inferences is 0; expected at least 1");
  }
  const double n = static_cast<double>(inferences);
  const double k = 1.0 / n;
  TimingPerInference r;
  r.inferences = n;
  r.steps = static_cast<double>(totals.steps) * k;
  r.latency_ns = totals.latency_ns * k;
  r.active_ns = totals.active_ns * k;
  r.barrier_ns = totals.barrier_ns * k;
  r.messages = static_cast<double>(totals.messages) * k;
  r.messages_within_tile = static_cast<double>(totals.messages_within_tile) * k;
  r.hops_east_west = static_cast<double>(totals.hops_east_west) * k;
  r.hops_north_south = static_cast<double>(totals.hops_north_south) * k;
  r.hops_inter_chip = static_cast<double>(totals.hops_inter_chip) * k;
  r.queueing_delay_ns = totals.queueing_delay_ns * k;
  r.max_queueing_delay_ns = totals.max_queueing_delay_ns;
  r.backpressure_stall_ns = totals.backpressure_stall_ns * k;
  r.blocked_messages = static_cast<double>(totals.blocked_messages) * k;
  r.max_link_utilisation = totals.max_link_utilisation;
  r.cores = totals.cores;
  for (CoreStageTime& c : r.cores) {
    c.input_ns = c.input_ns * k;
    c.update_ns = c.update_ns * k;
    c.output_ns = c.output_ns * k;
  }
  return r;
}

// ------------------------------------------------------------------ Impl

struct TimingModel::Impl {
  TimingOptions options;

  // Per core, Program.cores order.
  std::vector<std::uint32_t> core_id;
  std::vector<std::uint32_t> comp_end;  // global compartment index, exclusive
  std::uint64_t total_compartments = 0;

  // Per global compartment: its output-axon entries and their route totals;
  // per entry a route index, or kWithinTile.
  std::vector<CompRoutes> comp_routes;
  std::vector<std::uint32_t> out_route;
  std::vector<Route> routes;
  std::vector<std::uint32_t> route_links;

  std::vector<LinkInfo> links;
  std::vector<double> link_occupancy;
  std::uint32_t link_buffer = 0;  // messages per link buffer, 0 = unbounded

  // Per-step scratch, sized at Create.
  // Per link: busy time; idle (no message crossing or held at its end);
  // its buffer as an intrusive FIFO over msg_next (head, tail, count); the
  // messages waiting for a slot in it, an intrusive FIFO too.
  std::vector<double> link_busy;
  std::vector<std::uint8_t> link_idle;
  std::vector<std::uint32_t> fifo_head, fifo_tail, fifo_count;
  std::vector<std::uint32_t> wait_head, wait_tail;
  // Per message of the step (within-tile and routed), in injection order:
  // route (or kWithinTile), core index, nominal leave time (no stall), hop,
  // time it reached its current router, its queueing so far, list link.
  std::vector<std::uint32_t> msg_route, msg_core, msg_hop, msg_next;
  std::vector<double> msg_nominal, msg_arrive, msg_waited;
  // The event heap: each core's next routed message plus those in the
  // network, so it stays around the number of sending cores.
  std::vector<Event> heap;
  std::vector<double> core_clock;  // end of (B)
  std::vector<std::uint32_t> core_spikes;
  std::vector<std::uint32_t> core_messages;
  std::vector<std::uint32_t> core_first_msg, core_end_msg, core_cursor;
  std::vector<double> core_stall;
  std::vector<CoreCounters> delta;

  // Baseline for the counter deltas.
  std::vector<CoreCounters> prev;
  std::uint32_t prev_step = 0;

  StepTiming last;
  TimingTotals totals;

  Status CheckShape(const Engine& engine) const {
    if (engine.num_cores() != core_id.size() || engine.num_compartments() != total_compartments) {
      return InvalidArgumentError(
          "TimingModel: the engine has " + std::to_string(engine.num_cores()) + " cores and " +
          std::to_string(engine.num_compartments()) +
          " compartments; the timing model's program has " + std::to_string(core_id.size()) +
          " and " + std::to_string(total_compartments) + ". Create both from the same Program.");
    }
    const std::span<const CoreCounters> c = engine.counters();
    for (std::size_t k = 0; k < core_id.size(); ++k) {
      if (c[k].core_id != core_id[k]) {
        return InvalidArgumentError(
            "TimingModel: the engine's core " + std::to_string(k) + " has id " +
            std::to_string(c[k].core_id) + "; the timing model's program has " +
            std::to_string(core_id[k]) + ". Create both from the same Program.");
      }
    }
    return OkStatus();
  }

  Status ComputeDeltas(const Engine& engine);
  void Time(const Engine& engine);

  // The network simulation of Time() (per-step state below).
  void Issue(std::size_t core);
  void Cross(std::uint32_t link, std::uint32_t msg, double t);
  bool Admit(std::uint32_t link, std::uint32_t msg, double t);
  void LeaveOrigin(std::uint32_t msg, std::uint32_t hop, double t);
  void Release(std::uint32_t link, double t);
  std::size_t n_events_ = 0;
  double end_ = 0.0;
  double queueing_ = 0.0;
  double max_queueing_ = 0.0;
  double backpressure_ = 0.0;
  std::uint64_t blocked_ = 0;
};

Status TimingModel::Impl::ComputeDeltas(const Engine& engine) {
  const std::span<const CoreCounters> now = engine.counters();
  const std::uint32_t step = engine.current_step();
  if (step == 0) {
    return InvalidArgumentError(
        "TimingModel::Observe: the engine has not run a step (current_step() is 0); call it "
        "after Engine::Step()");
  }
  // Step 1 follows Create or ResetState, which zero the counters: they hold
  // exactly this step.
  bool whole = step == 1;
  if (!whole && step != prev_step + 1) {
    return InvalidArgumentError("TimingModel::Observe: the engine is at step " +
                                std::to_string(step) + " but the last observed step was " +
                                std::to_string(prev_step) +
                                "; call Observe after every Engine::Step() (or Rebase)");
  }
  if (!whole) {
    std::uint64_t now_updates = 0;
    std::uint64_t prev_updates = 0;
    bool decreased = false;
    for (std::size_t k = 0; k < now.size(); ++k) {
      now_updates += now[k].compartment_updates();
      prev_updates += prev[k].compartment_updates();
      for (std::size_t i = 0; i < kNumCounters; ++i) {
        decreased = decreased || now[k].value[i] < prev[k].value[i];
      }
    }
    // Every compartment is updated (active or inactive) once per step, so
    // one step adds exactly total_compartments updates.
    if (!decreased && now_updates == prev_updates + total_compartments) {
      whole = false;
    } else if (now_updates == total_compartments) {
      whole = true;  // ResetCounters() just before this step
    } else {
      return InvalidArgumentError(
          "TimingModel::Observe: the engine's counters hold " +
          std::to_string(now_updates - std::min(now_updates, prev_updates)) +
          " compartment updates since the last Observe, expected one step (" +
          std::to_string(total_compartments) +
          "); call Observe after every Engine::Step() "
          "(or Rebase)");
    }
  }
  for (std::size_t k = 0; k < now.size(); ++k) {
    for (std::size_t i = 0; i < kNumCounters; ++i) {
      delta[k].value[i] = whole ? now[k].value[i] : now[k].value[i] - prev[k].value[i];
    }
  }
  return OkStatus();
}

void TimingModel::Impl::Time(const Engine& engine) {
  const loihi::EnergyProfile& p = options.profile;
  const double msg_in = p.message_in_ns.value;
  const double syn_op = p.synaptic_op_ns.value;
  const double syn_op_sparse = p.synaptic_op_sparse_ns.value;
  const double active_ns = p.compartment_active_ns.value;
  const double inactive_ns = p.compartment_inactive_ns.value;
  const double spike_out = p.spike_out_ns.value;
  const double msg_out = p.message_out_ns.value;

  StepTiming& st = last;
  st.step = engine.current_step();
  end_ = 0.0;

  // (A) and (B) from the counter deltas.
  const std::size_t ncores = core_id.size();
  for (std::size_t k = 0; k < ncores; ++k) {
    const CoreCounters& d = delta[k];
    CoreStageTime& c = st.cores[k];
    const std::uint64_t sparse = d.value[Idx(Counter::kSynapticOpsSparse)];
    const std::uint64_t dense = d.value[Idx(Counter::kSynapticOps)] - sparse;
    c.input_ns = {static_cast<double>(d.value[Idx(Counter::kMessagesIn)]) * msg_in +
                  static_cast<double>(dense) * syn_op +
                  static_cast<double>(sparse) * syn_op_sparse};
    c.update_ns = {
        static_cast<double>(d.value[Idx(Counter::kCompartmentUpdatesActive)]) * active_ns +
        static_cast<double>(d.value[Idx(Counter::kCompartmentUpdatesInactive)]) * inactive_ns};
    core_clock[k] = c.input_ns.value + c.update_ns.value;
  }

  // (C): spikes arrive grouped by core, ascending. Nominal leave times are
  // base + spikes x spike_out + messages x message_out (counts so far on the
  // core), not a running sum, so that they carry no accumulated rounding.
  std::size_t n_msgs = 0;
  std::uint64_t within_msgs = 0;
  std::uint64_t ew = 0;
  std::uint64_t ns = 0;
  std::uint64_t ic = 0;
  const CompRoutes* const cr = comp_routes.data();
  const std::uint32_t* const orr = out_route.data();
  std::fill(core_spikes.begin(), core_spikes.end(), 0u);
  std::fill(core_messages.begin(), core_messages.end(), 0u);
  std::fill(core_first_msg.begin(), core_first_msg.end(), 0u);
  std::fill(core_end_msg.begin(), core_end_msg.end(), 0u);
  std::fill(core_stall.begin(), core_stall.end(), 0.0);
  const std::span<const std::uint32_t> spikes = engine.last_step_spikes();
  std::size_t i = 0;
  std::size_t k = 0;
  while (i < spikes.size()) {
    // One core's run of spikes.
    while (spikes[i] >= comp_end[k]) ++k;
    const std::uint32_t run_end = comp_end[k];
    const double clock = core_clock[k];
    std::uint32_t n_spk = 0;
    std::uint32_t sent = 0;
    core_first_msg[k] = static_cast<std::uint32_t>(n_msgs);
    for (; i < spikes.size() && spikes[i] < run_end; ++i) {
      const CompRoutes& c = cr[spikes[i]];
      within_msgs += c.within_tile;
      ew += c.hops_east_west;
      ns += c.hops_north_south;
      ic += c.hops_inter_chip;
      const double base = clock + static_cast<double>(++n_spk) * spike_out;
      for (std::uint32_t j = c.out_begin; j < c.out_end; ++j) {
        msg_nominal[n_msgs] = base + static_cast<double>(++sent) * msg_out;
        msg_route[n_msgs] = orr[j];
        msg_core[n_msgs] = static_cast<std::uint32_t>(k);
        ++n_msgs;
      }
    }
    core_end_msg[k] = static_cast<std::uint32_t>(n_msgs);
    core_spikes[k] = n_spk;
    core_messages[k] = sent;
  }
  st.messages = n_msgs;
  st.messages_within_tile = within_msgs;
  st.hops_east_west = ew;
  st.hops_north_south = ns;
  st.hops_inter_chip = ic;

  // The network, in global time order (see the header for the rules).
  std::fill(link_busy.begin(), link_busy.end(), 0.0);
  std::fill(link_idle.begin(), link_idle.end(), std::uint8_t{1});
  std::fill(fifo_count.begin(), fifo_count.end(), 0u);
  std::fill(wait_head.begin(), wait_head.end(), kNone);
  queueing_ = 0.0;
  max_queueing_ = 0.0;
  backpressure_ = 0.0;
  blocked_ = 0;
  n_events_ = 0;
  for (std::size_t c = 0; c < ncores; ++c) {
    core_cursor[c] = core_first_msg[c];
    Issue(c);
  }
  Event* const h = heap.data();
  const Route* const rt = routes.data();
  while (n_events_ > 0) {
    std::pop_heap(h, h + n_events_, Later{});
    const Event e = h[--n_events_];
    const std::uint32_t m = e.msg;
    const Route& route = rt[msg_route[m]];
    const std::uint32_t hop = msg_hop[m];
    if (hop == route.link_count) {  // delivered into the target core's input
      end_ = std::max(end_, e.t);
      max_queueing_ = std::max(max_queueing_, msg_waited[m]);
      Release(route_links[route.link_begin + hop - 1], e.t);
      continue;
    }
    const std::uint32_t l = route_links[route.link_begin + hop];
    if (Admit(l, m, e.t)) {
      LeaveOrigin(m, hop, e.t);
    } else {
      // The buffer is full: m waits at its origin (its core stalls, or it
      // holds the link it has just crossed) until a slot frees.
      ++blocked_;
      msg_next[m] = kNone;
      if (wait_head[l] == kNone) {
        wait_head[l] = m;
      } else {
        msg_next[wait_tail[l]] = m;
      }
      wait_tail[l] = m;
    }
  }

  double output_end = 0.0;
  for (std::size_t c = 0; c < ncores; ++c) {
    CoreStageTime& ct = st.cores[c];
    ct.output_ns = {static_cast<double>(core_spikes[c]) * spike_out +
                    static_cast<double>(core_messages[c]) * msg_out + core_stall[c]};
    output_end = std::max(output_end, core_clock[c] + ct.output_ns.value);
  }
  end_ = std::max(end_, output_end);

  st.active_ns = {end_};
  st.barrier_ns = loihi::BarrierTime(p, static_cast<int>(engine.tiles_in_use()));
  st.latency_ns = st.active_ns + st.barrier_ns;
  st.queueing_delay_ns = {queueing_};
  st.max_queueing_delay_ns = {max_queueing_};
  st.backpressure_stall_ns = {backpressure_};
  st.blocked_messages = blocked_;
  double busiest = 0.0;
  st.busiest_link = -1;
  for (std::size_t l = 0; l < link_busy.size(); ++l) {
    if (link_busy[l] > busiest) {
      busiest = link_busy[l];
      st.busiest_link = static_cast<std::int32_t>(l);
    }
  }
  st.max_link_utilisation = st.latency_ns.value > 0.0 ? busiest / st.latency_ns.value : 0.0;

  TimingTotals& tt = totals;
  tt.steps += 1;
  tt.latency_ns = tt.latency_ns + st.latency_ns;
  tt.active_ns = tt.active_ns + st.active_ns;
  tt.barrier_ns = tt.barrier_ns + st.barrier_ns;
  tt.messages += st.messages;
  tt.messages_within_tile += st.messages_within_tile;
  tt.hops_east_west += st.hops_east_west;
  tt.hops_north_south += st.hops_north_south;
  tt.hops_inter_chip += st.hops_inter_chip;
  tt.queueing_delay_ns = tt.queueing_delay_ns + st.queueing_delay_ns;
  tt.max_queueing_delay_ns = std::max(tt.max_queueing_delay_ns, st.max_queueing_delay_ns);
  tt.backpressure_stall_ns = tt.backpressure_stall_ns + st.backpressure_stall_ns;
  tt.blocked_messages += st.blocked_messages;
  tt.max_link_utilisation = std::max(tt.max_link_utilisation, st.max_link_utilisation);
  for (std::size_t c = 0; c < ncores; ++c) {
    CoreStageTime& a = tt.cores[c];
    const CoreStageTime& b = st.cores[c];
    a.input_ns = a.input_ns + b.input_ns;
    a.update_ns = a.update_ns + b.update_ns;
    a.output_ns = a.output_ns + b.output_ns;
  }
}

// Core c sends its next messages: within-tile ones need no link and arrive
// spike_within_tile after they leave; the first routed one becomes an event.
// Leave times are nominal + the core's stall so far.
void TimingModel::Impl::Issue(std::size_t c) {
  const double within = options.profile.spike_within_tile_ns.value;
  std::uint32_t j = core_cursor[c];
  const std::uint32_t stop = core_end_msg[c];
  for (; j < stop && (msg_route[j] & kWithinTile); ++j) {
    end_ = std::max(end_, msg_nominal[j] + core_stall[c] + within);
  }
  if (j < stop) {
    const double t = msg_nominal[j] + core_stall[c];
    msg_hop[j] = 0;
    msg_arrive[j] = t;
    msg_waited[j] = 0.0;
    heap[n_events_++] = Event{t, j};
    std::push_heap(heap.data(), heap.data() + n_events_, Later{});
    ++j;
  }
  core_cursor[c] = j;
}

// m starts crossing link l at t.
void TimingModel::Impl::Cross(std::uint32_t l, std::uint32_t m, double t) {
  const double wait = t - msg_arrive[m];
  queueing_ += wait;
  msg_waited[m] += wait;
  const double occ = link_occupancy[l];
  link_busy[l] += occ;
  link_idle[l] = 0;
  msg_hop[m] += 1;
  msg_arrive[m] = t + occ;
  heap[n_events_++] = Event{t + occ, m};
  std::push_heap(heap.data(), heap.data() + n_events_, Later{});
}

// m, at l's router at t, enters l (idle link) or its buffer; false: full.
bool TimingModel::Impl::Admit(std::uint32_t l, std::uint32_t m, double t) {
  if (link_idle[l]) {
    Cross(l, m, t);
    return true;
  }
  if (link_buffer != 0 && fifo_count[l] >= link_buffer) return false;
  msg_next[m] = kNone;
  if (fifo_count[l] == 0) {
    fifo_head[l] = m;
  } else {
    msg_next[fifo_tail[l]] = m;
  }
  fifo_tail[l] = m;
  fifo_count[l] += 1;
  return true;
}

// m has entered link `hop` of its route (its buffer or the link itself) at
// t: what it was holding is free. Its core sends on (hop 0), or the link it
// had crossed is released.
void TimingModel::Impl::LeaveOrigin(std::uint32_t m, std::uint32_t hop, double t) {
  if (hop == 0) {
    Issue(msg_core[m]);
    return;
  }
  const Route& route = routes[msg_route[m]];
  Release(route_links[route.link_begin + hop - 1], t);
}

// Link l's last message has left it at t: l starts its buffer's head, and
// the slot that frees takes the first message waiting for it, which in turn
// frees its own origin (a chain back along the blocked route, or a stalled
// core that sends on).
void TimingModel::Impl::Release(std::uint32_t l, double t) {
  for (;;) {
    if (fifo_count[l] == 0) {
      link_idle[l] = 1;
      return;
    }
    const std::uint32_t x = fifo_head[l];
    fifo_head[l] = msg_next[x];
    fifo_count[l] -= 1;
    Cross(l, x, t);
    const std::uint32_t w = wait_head[l];
    if (w == kNone) return;
    wait_head[l] = msg_next[w];
    const double blocked = t - msg_arrive[w];
    backpressure_ += blocked;
    Admit(l, w, t);  // l is crossing x and has a free slot: w enters the buffer
    const std::uint32_t hop = msg_hop[w];
    if (hop == 0) {
      core_stall[msg_core[w]] += blocked;
      Issue(msg_core[w]);
      return;
    }
    const Route& route = routes[msg_route[w]];
    l = route_links[route.link_begin + hop - 1];
  }
}

// ------------------------------------------------------------------ Create

StatusOr<TimingModel> TimingModel::Create(const ir::Program& program,
                                          const TimingOptions& options) {
  RETURN_IF_ERROR(ir::ValidateProgram(program));
  const loihi::EnergyProfile& p = options.profile;
  const std::pair<std::string_view, double> latencies[] = {
      {"synaptic_op_ns", p.synaptic_op_ns.value},
      {"synaptic_op_sparse_ns", p.synaptic_op_sparse_ns.value},
      {"compartment_active_ns", p.compartment_active_ns.value},
      {"compartment_inactive_ns", p.compartment_inactive_ns.value},
      {"spike_out_ns", p.spike_out_ns.value},
      {"message_out_ns", p.message_out_ns.value},
      {"message_in_ns", p.message_in_ns.value},
      {"spike_within_tile_ns", p.spike_within_tile_ns.value},
      {"hop_east_west_ns", p.hop_east_west_ns.value},
      {"hop_north_south_ns", p.hop_north_south_ns.value},
  };
  for (const auto& [field, v] : latencies) RETURN_IF_ERROR(CheckLatency(p.name, field, v));
  RETURN_IF_ERROR(loihi::ValidateBarrierCurve(p.name, p.barrier));
  if (p.link_buffer_messages < 0) {
    return InvalidArgumentError(
        "timing profile '" + std::string(p.name) + "': link_buffer_messages (" +
        std::to_string(p.link_buffer_messages) + ") must be >= 0 (0: unbounded)");
  }
  const int chips = program.geometry->num_chips;
  if (chips > 1) {
    if (chips > options.board.chips) {
      return InvalidArgumentError(
          "TimingModel: the program's geometry has " + std::to_string(chips) + " chips; board '" +
          std::string(options.board.name) + "' has " + std::to_string(options.board.chips) +
          ". Pick a larger board profile.");
    }
    RETURN_IF_ERROR(CheckLatency(options.board.name, "inter_chip_hop_ns",
                                 options.board.inter_chip_hop_ns.value));
  }

  std::uint64_t total_out = 0;
  std::uint64_t total_comp = 0;
  for (const auto& c : program.cores) {
    total_out += c->out_axons.size();
    total_comp += c->num_compartments;
  }
  constexpr std::uint64_t kMax32 = 0xFFFFFFF0u;
  // Route indices share their word with the kWithinTile flag.
  if (total_out >= kWithinTile || total_comp > kMax32) {
    return ResourceExhaustedError("TimingModel: program too large for 32-bit tables (" +
                                  std::to_string(total_comp) + " compartments, " +
                                  std::to_string(total_out) + " output axons)");
  }

  auto impl = std::make_unique<Impl>();
  Impl& m = *impl;
  m.options = options;
  m.total_compartments = total_comp;

  struct Loc {
    int chip, x, y;
  };
  std::map<std::uint32_t, Loc> loc_of;
  for (const auto& c : program.cores) {
    loc_of[c->id] = {c->location->chip(), c->location->tile_x(), c->location->tile_y()};
  }

  std::map<std::tuple<int, int, int, int, int>, std::uint32_t> link_index;  // chip,x,y,kind,to
  auto link = [&](LinkKind kind, int chip, int x, int y, int to_chip) {
    const auto key = std::make_tuple(chip, x, y, static_cast<int>(kind), to_chip);
    const auto it = link_index.find(key);
    if (it != link_index.end()) return it->second;
    LinkInfo info;
    info.kind = kind;
    info.chip = static_cast<std::uint16_t>(chip);
    info.to_chip = static_cast<std::uint16_t>(to_chip);
    info.tile_x = static_cast<std::uint8_t>(x);
    info.tile_y = static_cast<std::uint8_t>(y);
    info.occupancy_ns = kind == LinkKind::kInterChip ? options.board.inter_chip_hop_ns
                        : (kind == LinkKind::kEast || kind == LinkKind::kWest)
                            ? p.hop_east_west_ns
                            : p.hop_north_south_ns;
    const auto id = static_cast<std::uint32_t>(m.links.size());
    m.links.push_back(info);
    link_index.emplace(key, id);
    return id;
  };

  std::map<std::tuple<int, int, int, int, int, int>, std::uint32_t> route_index;
  auto route = [&](const Loc& s, const Loc& d) {
    const auto key = std::make_tuple(s.chip, s.x, s.y, d.chip, d.x, d.y);
    const auto it = route_index.find(key);
    if (it != route_index.end()) return it->second;
    Route r;
    r.link_begin = static_cast<std::uint32_t>(m.route_links.size());
    if (s.chip == d.chip && s.x == d.x && s.y == d.y) {
      r.within_tile = true;
    } else {
      int x = s.x;
      int y = s.y;
      while (x != d.x) {
        const LinkKind kind = d.x > x ? LinkKind::kEast : LinkKind::kWest;
        m.route_links.push_back(link(kind, s.chip, x, y, s.chip));
        x += d.x > x ? 1 : -1;
        r.hops_east_west += 1;
      }
      while (y != d.y) {
        const LinkKind kind = d.y > y ? LinkKind::kNorth : LinkKind::kSouth;
        m.route_links.push_back(link(kind, s.chip, x, y, s.chip));
        y += d.y > y ? 1 : -1;
        r.hops_north_south += 1;
      }
      if (s.chip != d.chip) {
        m.route_links.push_back(link(LinkKind::kInterChip, s.chip, 0, 0, d.chip));
        r.hops_inter_chip = 1;
      }
    }
    r.link_count = static_cast<std::uint32_t>(m.route_links.size()) - r.link_begin;
    const auto id = static_cast<std::uint32_t>(m.routes.size());
    m.routes.push_back(r);
    route_index.emplace(key, id);
    return id;
  };

  m.comp_routes.reserve(total_comp);
  m.out_route.reserve(total_out);
  std::uint32_t comp = 0;
  for (const auto& c : program.cores) {
    const Loc src = loc_of.at(c->id);
    for (std::uint32_t i = 0; i < c->num_compartments; ++i) {
      CompRoutes cr;
      cr.out_begin = static_cast<std::uint32_t>(m.out_route.size());
      for (std::uint32_t j = c->out_axon_offset[i]; j < c->out_axon_offset[i + 1]; ++j) {
        // ValidateProgram checked that every target core exists.
        const std::uint32_t r = route(src, loc_of.at(c->out_axons[j].core()));
        const Route& rr = m.routes[r];
        cr.within_tile += rr.within_tile ? 1 : 0;
        cr.hops_east_west += rr.hops_east_west;
        cr.hops_north_south += rr.hops_north_south;
        cr.hops_inter_chip += rr.hops_inter_chip;
        m.out_route.push_back(rr.within_tile ? kWithinTile : r);
      }
      cr.out_end = static_cast<std::uint32_t>(m.out_route.size());
      m.comp_routes.push_back(cr);
    }
    comp += c->num_compartments;
    m.core_id.push_back(c->id);
    m.comp_end.push_back(comp);
  }

  m.link_occupancy.reserve(m.links.size());
  for (const LinkInfo& l : m.links) m.link_occupancy.push_back(l.occupancy_ns.value);
  const std::size_t nlinks = m.links.size();
  m.link_buffer = static_cast<std::uint32_t>(p.link_buffer_messages);
  m.link_busy.assign(nlinks, 0.0);
  m.link_idle.assign(nlinks, 1);
  m.fifo_head.assign(nlinks, kNone);
  m.fifo_tail.assign(nlinks, kNone);
  m.fifo_count.assign(nlinks, 0);
  m.wait_head.assign(nlinks, kNone);
  m.wait_tail.assign(nlinks, kNone);
  // Each compartment spikes at most once a step: at most total_out messages.
  const std::size_t max_msgs = std::max<std::uint64_t>(total_out, 1);
  m.msg_route.assign(max_msgs, 0);
  m.msg_core.assign(max_msgs, 0);
  m.msg_hop.assign(max_msgs, 0);
  m.msg_next.assign(max_msgs, kNone);
  m.msg_nominal.assign(max_msgs, 0.0);
  m.msg_arrive.assign(max_msgs, 0.0);
  m.msg_waited.assign(max_msgs, 0.0);
  m.heap.resize(max_msgs);
  const std::size_t ncores = m.core_id.size();
  m.core_clock.assign(ncores, 0.0);
  m.core_spikes.assign(ncores, 0);
  m.core_messages.assign(ncores, 0);
  m.core_first_msg.assign(ncores, 0);
  m.core_end_msg.assign(ncores, 0);
  m.core_cursor.assign(ncores, 0);
  m.core_stall.assign(ncores, 0.0);
  m.delta.resize(ncores);
  m.prev.resize(ncores);
  m.last.cores.resize(ncores);
  m.totals.cores.resize(ncores);
  for (std::size_t k = 0; k < ncores; ++k) {
    m.prev[k].core_id = m.core_id[k];
    m.delta[k].core_id = m.core_id[k];
    m.last.cores[k].core_id = m.core_id[k];
    m.totals.cores[k].core_id = m.core_id[k];
  }
  return TimingModel(std::move(impl));
}

TimingModel::TimingModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TimingModel::TimingModel(TimingModel&&) noexcept = default;
TimingModel& TimingModel::operator=(TimingModel&&) noexcept = default;
TimingModel::~TimingModel() = default;

Status TimingModel::Observe(const Engine& engine) {
  Impl& m = *impl_;
  RETURN_IF_ERROR(m.CheckShape(engine));
  RETURN_IF_ERROR(m.ComputeDeltas(engine));
  m.Time(engine);
  const std::span<const CoreCounters> now = engine.counters();
  std::copy(now.begin(), now.end(), m.prev.begin());
  m.prev_step = engine.current_step();
  return OkStatus();
}

Status TimingModel::Rebase(const Engine& engine) {
  Impl& m = *impl_;
  RETURN_IF_ERROR(m.CheckShape(engine));
  const std::span<const CoreCounters> now = engine.counters();
  std::copy(now.begin(), now.end(), m.prev.begin());
  m.prev_step = engine.current_step();
  return OkStatus();
}

const StepTiming& TimingModel::last_step() const { return impl_->last; }
const TimingTotals& TimingModel::totals() const { return impl_->totals; }

void TimingModel::ResetTotals() {
  TimingTotals& t = impl_->totals;
  std::vector<CoreStageTime> cores = std::move(t.cores);
  t = TimingTotals{};
  for (CoreStageTime& c : cores) c = CoreStageTime{c.core_id, {}, {}, {}};
  t.cores = std::move(cores);
}

std::span<const LinkInfo> TimingModel::links() const { return impl_->links; }
const TimingOptions& TimingModel::options() const { return impl_->options; }

std::size_t TimingModel::memory_bytes() const {
  const Impl& m = *impl_;
  auto b = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  return sizeof(Impl) + b(m.core_id) + b(m.comp_end) + b(m.comp_routes) + b(m.out_route) +
         b(m.routes) + b(m.route_links) + b(m.links) + b(m.link_occupancy) + b(m.link_busy) +
         b(m.link_idle) + b(m.fifo_head) + b(m.fifo_tail) + b(m.fifo_count) + b(m.wait_head) +
         b(m.wait_tail) + b(m.msg_route) + b(m.msg_core) + b(m.msg_hop) + b(m.msg_next) +
         b(m.msg_nominal) + b(m.msg_arrive) + b(m.msg_waited) + b(m.heap) + b(m.core_clock) +
         b(m.core_spikes) + b(m.core_messages) + b(m.core_first_msg) + b(m.core_end_msg) +
         b(m.core_cursor) + b(m.core_stall) + b(m.delta) + b(m.prev) + b(m.last.cores) +
         b(m.totals.cores);
}

// ------------------------------------------------------------ formatting

std::string FormatStepTiming(const StepTiming& s) {
  std::string out = "step=" + std::to_string(s.step);
  AppendField(out, "latency_ns", s.latency_ns.value);
  AppendField(out, "active_ns", s.active_ns.value);
  AppendField(out, "barrier_ns", s.barrier_ns.value);
  AppendField(out, "messages", s.messages);
  AppendField(out, "within_tile", s.messages_within_tile);
  AppendField(out, "hops_ew", s.hops_east_west);
  AppendField(out, "hops_ns", s.hops_north_south);
  AppendField(out, "hops_ic", s.hops_inter_chip);
  AppendField(out, "queueing_ns", s.queueing_delay_ns.value);
  AppendField(out, "max_queueing_ns", s.max_queueing_delay_ns.value);
  AppendField(out, "backpressure_ns", s.backpressure_stall_ns.value);
  AppendField(out, "blocked", s.blocked_messages);
  AppendField(out, "max_link_util", s.max_link_utilisation);
  out += " busiest_link=" + std::to_string(s.busiest_link);
  AppendCores(out, s.cores);
  return out;
}

std::string FormatTimingTotals(const TimingTotals& t) {
  std::string out = "steps=" + std::to_string(t.steps);
  AppendField(out, "latency_ns", t.latency_ns.value);
  AppendField(out, "active_ns", t.active_ns.value);
  AppendField(out, "barrier_ns", t.barrier_ns.value);
  AppendField(out, "messages", t.messages);
  AppendField(out, "within_tile", t.messages_within_tile);
  AppendField(out, "hops_ew", t.hops_east_west);
  AppendField(out, "hops_ns", t.hops_north_south);
  AppendField(out, "hops_ic", t.hops_inter_chip);
  AppendField(out, "queueing_ns", t.queueing_delay_ns.value);
  AppendField(out, "max_queueing_ns", t.max_queueing_delay_ns.value);
  AppendField(out, "backpressure_ns", t.backpressure_stall_ns.value);
  AppendField(out, "blocked", t.blocked_messages);
  AppendField(out, "max_link_util", t.max_link_utilisation);
  AppendCores(out, t.cores);
  return out;
}

}  // namespace sddpg::runtime
