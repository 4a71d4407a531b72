// nav-eval: closed-loop evaluation of the spiking controller in the 2-D
// simulator of a Gazebo world (DESIGN.md "nav-eval"), and the episode
// generator for the SDDPG training environments (SDDPG.md 4).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "parallel_episodes.h"
#include "sddpg/base/file_util.h"
#include "sddpg/formats/checkpoint.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/traces.h"
#include "sddpg/nav/evaluation.h"
#include "sddpg/nav/nav_controller.h"
#include "sddpg/runtime/distributed_words.h"
#include "sddpg/runtime/emu_scale_cli.h"
#include "sddpg/runtime/html_report.h"
#include "sddpg/runtime/report.h"
#include "sddpg/runtime/run_trace.h"
#include "sddpg/sim/episodes.h"
#include "sddpg/sim/world.h"
#include "sddpg/x86_host/host_model.h"

namespace {

using sddpg::Status;
using sddpg::StatusOr;
namespace nav = sddpg::nav;
namespace formats = sddpg::formats;
namespace ir = sddpg::ir;
namespace sim = sddpg::sim;

struct Args {
  std::string world;
  std::string episodes;
  std::string model;
  std::string out;
  std::string backend = "emulator";
  std::vector<std::string> checkpoint;
  std::uint64_t seed = 1;
  double action_noise = 0.01;
  double lidar_noise = 0.01;
  double velocity_lag = 0.0;
  int max_steps = 1000;
  std::string energy_profile = "davies2018";
  std::string record_states;
  std::string html;
  int html_inferences = 100;
  std::string generate;  // env1..env4, all, or 1..4
  int count = 50;
  bool quiet = false;
  int threads = 1;  // --threads: episodes in parallel, results identical
};

StatusOr<std::vector<int>> ParseEnvList(const std::string& text) {
  if (text == "all") return std::vector<int>{1, 2, 3, 4};
  std::string t = text;
  if (t.starts_with("env")) t = t.substr(3);
  if (t.size() == 1 && t[0] >= '1' && t[0] <= '4') return std::vector<int>{t[0] - '0'};
  return sddpg::InvalidArgumentError("--generate: unknown environment \"" + text +
                                     "\" (expected env1, env2, env3, env4 or all)");
}

Status Generate(const Args& args) {
  ASSIGN_OR_RETURN(const sim::World world, sim::ReadWorldFile(args.world));
  ASSIGN_OR_RETURN(const std::vector<int> envs, ParseEnvList(args.generate));
  const sim::SegmentIndex index(world);
  std::vector<sim::EpisodeSpec> all;
  for (int env : envs) {
    ASSIGN_OR_RETURN(const sim::TrainingEnv spec, sim::GetTrainingEnv(env));
    ASSIGN_OR_RETURN(const std::vector<sim::EpisodeSpec> episodes,
                     sim::GenerateEpisodes(index, spec, args.count, args.seed));
    all.insert(all.end(), episodes.begin(), episodes.end());
  }
  const std::string text = sim::FormatEpisodesCsv(all);
  if (args.episodes.empty()) {
    std::cout << text;
    return sddpg::OkStatus();
  }
  RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.episodes, text));
  if (!args.quiet) {
    std::cerr << "nav-eval: wrote " << all.size() << " episodes (" << args.generate << ", seed "
              << args.seed << ") to " << args.episodes << "\n";
  }
  return sddpg::OkStatus();
}

void Progress(int done, int total, const nav::EvalSummary& s) {
  constexpr int kWidth = 30;
  const int filled = total > 0 ? done * kWidth / total : kWidth;
  std::fprintf(stderr, "\r[%s%s] %d/%d  success %d  collision %d  timeout %d",
               std::string(filled, '#').c_str(), std::string(kWidth - filled, ' ').c_str(), done,
               total, s.success, s.collision, s.timeout);
  if (done == total) std::fputc('\n', stderr);
  std::fflush(stderr);
}

// --html RUN.html: the run report page of the emulator backend (every
// episode's inferences, the first --html-inferences step by step, timed
// cycle by cycle) with the episodes' routes and the summary figures.
struct NavHtml {
  std::unique_ptr<sddpg::runtime::RunTrace> trace;  // stable: the backend points at it
  ir::Program program;

  static StatusOr<NavHtml> Start(const Args& args, nav::BackendOptions* options) {
    NavHtml html;
    if (args.html.empty()) return html;
    ASSIGN_OR_RETURN(html.program, formats::ReadProgramFile(args.model));
    ASSIGN_OR_RETURN(const sddpg::runtime::Engine engine,
                     sddpg::runtime::Engine::Create(html.program));
    sddpg::runtime::RunTraceOptions trace_options;
    trace_options.max_inferences = args.html_inferences;
    ASSIGN_OR_RETURN(sddpg::runtime::RunTrace trace,
                     sddpg::runtime::RunTrace::Create(html.program, engine, trace_options));
    html.trace = std::make_unique<sddpg::runtime::RunTrace>(std::move(trace));
    options->observer = html.trace.get();
    // Cycle timing changes no spike, count or energy; it adds the critical path.
    options->timing = sddpg::runtime::TimingMode::kCycle;
    return html;
  }

  StatusOr<std::string> Render(const Args& args, const std::string& routes_svg,
                               const std::string& summary_json) const {
    if (trace == nullptr) return std::string();
    namespace runtime = sddpg::runtime;
    ASSIGN_OR_RETURN(const sddpg::loihi::EnergyProfile* profile,
                     sddpg::loihi::FindEnergyProfile(args.energy_profile));
    ASSIGN_OR_RETURN(const sddpg::loihi::BoardProfile* board,
                     sddpg::loihi::FindBoardProfile(runtime::ControllerConfig{}.board));
    runtime::RunTotals totals;
    totals.program_path = args.model;
    totals.inferences = trace->inferences();
    totals.timesteps = static_cast<int>(program.schedule->timesteps);
    totals.epoch_steps = static_cast<int>(program.schedule->epoch_length);
    totals.reset_policy =
        std::string(sddpg::x86_host::ResetPolicyName(runtime::ControllerConfig{}.reset));
    totals.timing = runtime::TimingMode::kCycle;
    totals.counters = trace->counters();
    totals.chip_us_total = trace->chip_time_us();
    const double n = std::max(1, trace->inferences());
    totals.host = {trace->host_time_us() / n, trace->host_energy_uj() / n};
    totals.host_model = &sddpg::x86_host::CalibratedKapohoBayHost(profile->name);
    totals.profile = profile;
    totals.board = board;
    const runtime::RunSummary summary = runtime::SummarizeRun(totals);
    runtime::HtmlReportInput input;
    input.title = "nav-eval " + args.episodes + " on " + args.model;
    input.program = &program;
    input.summary = &summary;
    input.profile = profile;
    input.board = board;
    input.trace = trace.get();
    input.routes_svg = routes_svg;
    input.navigation_json = summary_json;
    return runtime::RenderHtmlReport(input);
  }
};

// One controller with its own backend (and, for the emulator, its own
// engine): one per --threads thread.
StatusOr<std::unique_ptr<nav::SanNavController>> MakeController(const Args& args,
                                                                nav::BackendKind kind,
                                                                const nav::BackendOptions& options,
                                                                bool* energy_modelled) {
  std::unique_ptr<nav::ActorBackend> backend;
  if (kind == nav::BackendKind::kEmulator) {
    if (args.model.empty()) {
      return sddpg::InvalidArgumentError("--backend emulator needs --model NET.lnet");
    }
    ASSIGN_OR_RETURN(ir::Program program, formats::ReadProgramFile(args.model));
    ASSIGN_OR_RETURN(backend, nav::MakeEmulatorBackend(std::move(program), options));
  } else if (kind == nav::BackendKind::kDdpg) {
    if (args.checkpoint.empty()) {
      return sddpg::InvalidArgumentError(
          "--backend ddpg needs --checkpoint MODEL.pt (the DDPG actor, e.g. ddpg.pt)");
    }
    ASSIGN_OR_RETURN(const formats::ActorModel actor,
                     formats::LoadActorCheckpoint(args.checkpoint));
    if (!std::holds_alternative<ir::AnnModel>(actor)) {
      return sddpg::InvalidArgumentError("--checkpoint " + args.checkpoint.front() +
                                         " holds a spiking actor; the ddpg backend runs the deep "
                                         "DDPG actor (ddpg.pt or ddpg_poisson.pt)");
    }
    ASSIGN_OR_RETURN(backend, nav::MakeDdpgBackend(std::get<ir::AnnModel>(actor), options));
  } else {
    if (args.checkpoint.empty()) {
      return sddpg::InvalidArgumentError(
          "--backend float needs --checkpoint WEIGHTS.p BIAS.p (the float model to run)");
    }
    ASSIGN_OR_RETURN(const formats::ActorModel actor,
                     formats::LoadActorCheckpoint(args.checkpoint));
    if (!std::holds_alternative<ir::SanModel>(actor)) {
      return sddpg::InvalidArgumentError("--checkpoint " + args.checkpoint.front() +
                                         " holds a non-spiking actor; the float backend runs a "
                                         "SAN (SDDPG weights/bias pickles)");
    }
    ASSIGN_OR_RETURN(backend, nav::MakeFloatBackend(std::get<ir::SanModel>(actor), options));
  }
  *energy_modelled = backend->models_energy();
  auto controller = std::make_unique<nav::SanNavController>();
  RETURN_IF_ERROR(controller->configure(std::move(backend)));
  return controller;
}

// What an evaluation needs before the first episode; under mpirun every
// rank prepares alike and the ranks agree on its status before any runs.
struct Prepared {
  nav::BackendKind kind = nav::BackendKind::kEmulator;
  sim::World world;
  std::vector<sim::EpisodeSpec> episodes;
  NavHtml html;
  bool energy_modelled = false;
  std::vector<std::unique_ptr<nav::SanNavController>> controllers;
};

Status Prepare(const Args& args, int ranks, bool leader, Prepared* p) {
  ASSIGN_OR_RETURN(p->kind, nav::ParseBackendName(args.backend));
  if (args.episodes.empty()) return sddpg::InvalidArgumentError("--episodes is required");
  if (args.out.empty()) return sddpg::InvalidArgumentError("--out DIR is required");
  if (args.max_steps < 1) {
    return sddpg::InvalidArgumentError("--max-steps must be >= 1, got " +
                                       std::to_string(args.max_steps));
  }
  ASSIGN_OR_RETURN(p->world, sim::ReadWorldFile(args.world));
  ASSIGN_OR_RETURN(p->episodes, sim::ReadEpisodesCsv(args.episodes));

  if (args.threads < 1) {
    return sddpg::InvalidArgumentError("--threads must be >= 1, got " +
                                       std::to_string(args.threads));
  }
  if (ranks > 1 && (!args.record_states.empty() || !args.html.empty())) {
    return sddpg::InvalidArgumentError(
        std::string(args.html.empty() ? "--record-states" : "--html") +
        " needs one process (not mpirun -np " + std::to_string(ranks) +
        "): it records the inferences in the order the serial run makes them");
  }
  if (args.threads > 1 && !args.record_states.empty()) {
    return sddpg::InvalidArgumentError(
        "--record-states needs --threads 1 (states are recorded "
        "in the order the serial run visits them)");
  }
  if (args.threads > 1 && !args.html.empty()) {
    return sddpg::InvalidArgumentError(
        "--html needs --threads 1 (the page records the inferences step by step in the order "
        "the serial run makes them)");
  }
  nav::BackendOptions options;
  options.seed = args.seed;
  options.action_noise = args.action_noise;
  options.energy_profile = args.energy_profile;
  if (!args.html.empty() && p->kind != nav::BackendKind::kEmulator) {
    return sddpg::InvalidArgumentError(
        "--html reports the emulated chip: it needs --backend emulator");
  }
  ASSIGN_OR_RETURN(p->html, NavHtml::Start(args, &options));
  for (int t = 0; t < args.threads; ++t) {
    ASSIGN_OR_RETURN(auto made, MakeController(args, p->kind, options, &p->energy_modelled));
    p->controllers.push_back(std::move(made));
  }
  if (!leader) return sddpg::OkStatus();  // rank 0 alone writes the outputs
  std::error_code ec;
  std::filesystem::create_directories(args.out, ec);
  if (ec || !std::filesystem::is_directory(args.out)) {
    return sddpg::InvalidArgumentError("--out " + args.out + ": cannot create directory (" +
                                       ec.message() + ")");
  }
  return sddpg::OkStatus();
}

Status Evaluate(const Args& args, const sddpg::runtime::ScaleSession& where) {
  const int ranks = where.ranks();
  const bool leader = where.rank() == 0;
  Prepared prepared;
  Status ready = Prepare(args, ranks, leader, &prepared);
  if (ranks > 1) ready = sddpg::runtime::AgreeOnStatus(*where.context(), ready);
  RETURN_IF_ERROR(ready);
  const nav::BackendKind kind = prepared.kind;
  const sim::World& world = prepared.world;
  const std::vector<sim::EpisodeSpec>& episodes = prepared.episodes;
  const NavHtml& html = prepared.html;
  const bool energy_modelled = prepared.energy_modelled;
  const auto& controllers = prepared.controllers;
  nav::SanNavController& controller = *controllers[0];

  sim::SimConfig sim_config;
  sim_config.lidar.noise_sd_m = args.lidar_noise;
  sim_config.robot.velocity_lag_s = args.velocity_lag;
  sim_config.max_steps = args.max_steps;
  const sim::Simulator sim(world, sim_config);

  const bool tty = isatty(STDERR_FILENO) != 0 && !args.quiet && leader;
  std::vector<float> states;
  std::vector<float>* states_ptr = args.record_states.empty() ? nullptr : &states;
  std::vector<sim::EpisodeResult> results;
  results.reserve(episodes.size());
  const int count = static_cast<int>(episodes.size());
  const auto t0 = std::chrono::steady_clock::now();
  if (ranks > 1 || args.threads > 1) {
    const std::vector<int> mine = nav::EpisodesOfRank(count, where.rank(), ranks);
    nav::EpisodeBatch batch = nav::RunEpisodesInParallel(
        sim, episodes, mine, controllers, args.seed, [&](int done, int total) {
          if (!tty) return;
          std::fprintf(stderr, "\r%d/%d episodes%s", done, total, ranks > 1 ? " on rank 0" : "");
          if (done == total) std::fputc('\n', stderr);
        });
    if (ranks > 1) {
      sddpg::runtime::WordWriter packed;
      nav::PackEpisodes(batch, packed);
      const auto gathered = sddpg::runtime::GatherWords(*where.context(), packed.words());
      if (!leader) return sddpg::OkStatus();  // rank 0 alone writes the outputs
      batch = nav::UnpackEpisodes(gathered, count);
    }
    RETURN_IF_ERROR(batch.status);  // the serial run's error: the first in episode order
    results = std::move(batch.results);
  }
  for (std::size_t n = results.size(); ranks == 1 && args.threads == 1 && n < episodes.size();
       ++n) {
    ASSIGN_OR_RETURN(sim::EpisodeResult r,
                     sim.RunEpisode(episodes[n], controller,
                                    sim::EpisodeSeed(args.seed, static_cast<int>(n)), states_ptr));
    results.push_back(std::move(r));
    if (tty)
      Progress(static_cast<int>(n + 1), static_cast<int>(episodes.size()),
               nav::Summarize(results, energy_modelled));
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const nav::EvalSummary summary = nav::Summarize(results, energy_modelled);

  // Every output is built before the first is written.
  nlohmann::ordered_json extra;
  extra["backend"] = args.backend;
  extra["model"] = kind == nav::BackendKind::kEmulator ? args.model : "";
  extra["checkpoint"] = args.checkpoint;
  extra["world"] = args.world;
  extra["episodes_file"] = args.episodes;
  extra["seed"] = args.seed;
  extra["action_noise"] = args.action_noise;
  extra["lidar_noise_sd_m"] = args.lidar_noise;
  extra["velocity_lag_s"] = args.velocity_lag;
  extra["max_steps"] = args.max_steps;
  if (energy_modelled) extra["energy_profile"] = args.energy_profile;
  const std::string csv = nav::FormatResultsCsv(results);
  const std::string json = nav::FormatSummaryJson(summary, extra.dump());
  const std::string routes = nav::RoutesSvg(world, episodes, results);
  const std::string heatmap = nav::HeatmapSvg(world, results);
  ASSIGN_OR_RETURN(const std::string html_text, html.Render(args, routes, json));
  std::string states_text;
  if (states_ptr != nullptr) {
    ir::StatesTrace trace;
    trace.num_inputs = sim::kNetworkInputs;
    trace.probabilities = std::move(states);
    ASSIGN_OR_RETURN(states_text, formats::FormatStatesCsv(trace));
  }
  const std::filesystem::path dir(args.out);
  RETURN_IF_ERROR(sddpg::WriteFileAtomically((dir / "episodes.csv").string(), csv));
  RETURN_IF_ERROR(sddpg::WriteFileAtomically((dir / "summary.json").string(), json));
  RETURN_IF_ERROR(sddpg::WriteFileAtomically((dir / "routes.svg").string(), routes));
  RETURN_IF_ERROR(sddpg::WriteFileAtomically((dir / "heatmap.svg").string(), heatmap));
  if (states_ptr != nullptr) {
    RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.record_states, states_text));
  }
  if (!args.html.empty()) RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.html, html_text));
  if (!args.quiet) {
    std::fprintf(stderr,
                 "nav-eval: %zu episodes (%s): %d success, %d collision, %d timeout "
                 "(success rate %.3f); %lld inferences in %.1f s wall (measured)\n",
                 results.size(), args.backend.c_str(), summary.success, summary.collision,
                 summary.timeout, summary.success_rate, static_cast<long long>(summary.inferences),
                 wall_s);
    if (!args.html.empty()) std::fprintf(stderr, "nav-eval: html report: %s\n", args.html.c_str());
  }
  return sddpg::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  // Under mpirun the episodes are spread over the ranks (rank 0 writes).
  auto session = sddpg::runtime::ScaleSession::Start(&argc, &argv, "nav-eval");
  if (!session.ok()) {
    std::cerr << "nav-eval: error: " << session.status().message() << "\n";
    return 1;
  }
  const sddpg::runtime::ScaleSession& where = **session;
  CLI::App app{
      "nav-eval: drives a simulated TurtleBot (2-D, differential drive, 720-beam lidar) with the\n"
      "spiking actor in closed loop, episode by episode, in a Gazebo SDF world. The emulator\n"
      "backend runs the compiled program (.lnet) on the emulated chip; the float backend runs the\n"
      "checkpoint in float32 with the same encoder and decoder; the ddpg backend runs the deep\n"
      "DDPG actor (ddpg.pt, ddpg_poisson.pt) for the paper's comparison. With --generate it "
      "instead\n"
      "samples start/goal episodes for the SDDPG training environments."};
  app.set_version_flag("--version", "nav-eval 0.1.0");
  Args args;
  app.add_option("--world", args.world, "Gazebo SDF world (1.4-1.6)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--episodes", args.episodes,
                 "EPISODES.csv (start_x,start_y,start_yaw,goal_x,goal_y): read to evaluate, "
                 "written with --generate (stdout if omitted)");
  app.add_option("--model", args.model, "Compiled program (.lnet) for the emulator backend");
  app.add_option("--out", args.out,
                 "Output directory: episodes.csv, summary.json, routes.svg, heatmap.svg");
  app.add_option("--backend", args.backend,
                 "emulator (the chip), float (the SAN checkpoint) or ddpg (the deep actor)")
      ->check(CLI::IsMember({"emulator", "float", "ddpg"}))
      ->capture_default_str();
  app.add_option("--checkpoint", args.checkpoint,
                 "WEIGHTS.p BIAS.p for --backend float, MODEL.pt for --backend ddpg")
      ->expected(1, 2);
  app.add_option("--seed", args.seed,
                 "Seed of the Poisson encoder, action noise and lidar noise (and of --generate)")
      ->capture_default_str();
  app.add_option("--action-noise", args.action_noise, "e in a = (1-e) a + e N(0,1)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--lidar-noise", args.lidar_noise, "Lidar range noise sd (m); 0 for none")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--velocity-lag", args.velocity_lag,
                 "First-order lag time constant (s) of the achieved speeds; 0 = none")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  app.add_option("--max-steps", args.max_steps, "Steps before a timeout")->capture_default_str();
  app.add_option("--energy-profile", args.energy_profile,
                 "Chip energy profile (emulator): davies2018 or sanafe; energy_uj is modelled "
                 "chip + calibrated host, as loihi-emu's total")
      ->check(CLI::IsMember({"davies2018", "sanafe"}))
      ->capture_default_str();
  app.add_option("--record-states", args.record_states,
                 "Write every step's 24 input probabilities as STATES.csv (p0..p23), the "
                 "loihi-emu --states format");
  app.add_option("--html", args.html,
                 "RUN.html: one self-contained page (no external URL) of the emulator run: the "
                 "chip mesh, energy per category and layer, spike rasters and critical paths "
                 "(with cycle timing) of the first --html-inferences, and the routes");
  app.add_option("--html-inferences", args.html_inferences,
                 "Inferences recorded step by step for --html")
      ->check(CLI::Range(0, 10000))
      ->capture_default_str();
  auto* gen = app.add_option("--generate", args.generate,
                             "Sample episodes instead: env1|env2|env3|env4|all (SDDPG.md 4)");
  app.add_option("--count", args.count, "Episodes per environment with --generate")
      ->check(CLI::Range(1, sim::kMaxEpisodes))
      ->capture_default_str();
  // The brief's spelling: --generate-episodes N --env E.
  int generate_n = 0;
  std::string env;
  auto* gen_n = app.add_option("--generate-episodes", generate_n,
                               "Same as --generate ENV --count N, with --env 1..4|all")
                    ->check(CLI::Range(1, sim::kMaxEpisodes));
  app.add_option("--env", env, "Environment for --generate-episodes: 1..4 or all");
  gen->excludes(gen_n);
  app.add_flag("-q,--quiet", args.quiet, "Print nothing on success");
  app.add_option("--threads", args.threads,
                 "Run episodes on this many threads, one controller (and emulator) each; every "
                 "episode is seeded from --seed and its index, so the outputs are identical to "
                 "--threads 1 (not with --record-states or --html). Under `mpirun -np N "
                 "nav-eval ...` the episodes are also spread over the N ranks (each running "
                 "this many threads) and rank 0 alone writes the same outputs")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  try {
    app.parse(argc, argv);
    if (generate_n > 0) {
      if (env.empty()) throw CLI::RequiredError("--env (with --generate-episodes)");
      args.generate = env;
      args.count = generate_n;
    }
  } catch (const CLI::ParseError& e) {
    return where.rank() == 0 ? app.exit(e) : 1;
  }
  if (!args.generate.empty() && where.rank() != 0) return 0;  // --generate: rank 0 alone
  const Status status = args.generate.empty() ? Evaluate(args, where) : Generate(args);
  if (!status.ok()) {
    // Under mpirun every rank has the same (agreed) error; rank 0 says it.
    if (where.rank() == 0) std::cerr << "nav-eval: error: " << status.message() << "\n";
    return 1;
  }
  return 0;
}
