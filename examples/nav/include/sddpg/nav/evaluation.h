// The evaluation outputs of nav-eval (DESIGN.md "nav-eval"): the summary,
// episodes.csv, summary.json and the route and heat-map figures of a run of
// sim::Simulator episodes.
#ifndef SDDPG_NAV_EVALUATION_H_
#define SDDPG_NAV_EVALUATION_H_

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/nav/nav_controller.h"
#include "sddpg/sim/simulator.h"

namespace sddpg::nav {

struct EvalSummary {
  int success = 0, collision = 0, timeout = 0;
  double success_rate = 0;
  double mean_path_m_success = 0;
  double mean_time_s_success = 0;
  std::int64_t inferences = 0;
  double energy_uj = 0;
  bool energy_modelled = false;
};
EvalSummary Summarize(const std::vector<sim::EpisodeResult>& results, bool energy_modelled);

// episodes.csv: episode,outcome,steps,path_m,time_s,energy_uj
std::string FormatResultsCsv(const std::vector<sim::EpisodeResult>& results);
// summary.json; `extra` (a JSON object text, may be empty) is merged in for
// provenance (backend, model, world, seed, command).
std::string FormatSummaryJson(const EvalSummary& summary, const std::string& extra_json);
// Obstacles, starts (circles), goals (crosses) and each route coloured by
// outcome (success green, collision red, timeout orange).
std::string RoutesSvg(const sim::World& world, const std::vector<sim::EpisodeSpec>& specs,
                      const std::vector<sim::EpisodeResult>& results);
// Per 1 m x 1 m cell: the fraction of the routes crossing it that succeeded.
std::string HeatmapSvg(const sim::World& world, const std::vector<sim::EpisodeResult>& results);

}  // namespace sddpg::nav

#endif  // SDDPG_NAV_EVALUATION_H_
