#include "sddpg/nav/evaluation.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>

#include <nlohmann/json.hpp>

namespace sddpg::nav {
namespace {

std::string Num(double v) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : "0";
}

std::string Fixed(double v, int digits = 3) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

const char* OutcomeColour(sim::Outcome o) {
  switch (o) {
    case sim::Outcome::kSuccess:
      return "#2e9e44";
    case sim::Outcome::kCollision:
      return "#d62728";
    case sim::Outcome::kTimeout:
      return "#ff9f1c";
  }
  return "black";
}

// World metres -> SVG pixels, y up.
struct Canvas {
  sim::Vec2 min, max;
  double scale = 25;  // px per metre
  double margin = 10;
  double X(double x) const { return margin + (x - min.x) * scale; }
  double Y(double y) const { return margin + (max.y - y) * scale; }
  double width() const { return 2 * margin + (max.x - min.x) * scale; }
  double height() const { return 2 * margin + (max.y - min.y) * scale; }
};

Canvas MakeCanvas(const sim::World& world, const std::vector<sim::EpisodeResult>& results) {
  Canvas c;
  c.min = world.min;
  c.max = world.max;
  for (const sim::EpisodeResult& r : results) {
    for (const sim::Vec2& p : r.route) {
      c.min = {std::min(c.min.x, p.x), std::min(c.min.y, p.y)};
      c.max = {std::max(c.max.x, p.x), std::max(c.max.y, p.y)};
    }
  }
  c.min = {std::floor(c.min.x) - 1, std::floor(c.min.y) - 1};
  c.max = {std::ceil(c.max.x) + 1, std::ceil(c.max.y) + 1};
  // Keep the picture a sensible size whatever the world's extent.
  const double extent = std::max(c.max.x - c.min.x, c.max.y - c.min.y);
  c.scale = std::clamp(1000.0 / std::max(extent, 1.0), 1e-3, 50.0);
  return c;
}

std::string SvgHeader(const Canvas& c, const std::string& title) {
  return "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + Fixed(c.width(), 1) +
         "\" height=\"" + Fixed(c.height() + 20, 1) +
         "\" font-family=\"sans-serif\" font-size=\"12\">\n"
         "<title>" +
         title + "</title>\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
}

std::string SvgSegments(const sim::World& world, const Canvas& c) {
  std::string out = "<g stroke=\"#333\" stroke-width=\"1.5\">\n";
  for (const sim::Segment& s : world.segments) {
    out += "<line x1=\"" + Fixed(c.X(s.a.x), 2) + "\" y1=\"" + Fixed(c.Y(s.a.y), 2) + "\" x2=\"" +
           Fixed(c.X(s.b.x), 2) + "\" y2=\"" + Fixed(c.Y(s.b.y), 2) + "\"/>\n";
  }
  return out + "</g>\n";
}

}  // namespace

EvalSummary Summarize(const std::vector<sim::EpisodeResult>& results, bool energy_modelled) {
  EvalSummary s;
  s.energy_modelled = energy_modelled;
  double path = 0, time = 0;
  for (const sim::EpisodeResult& r : results) {
    s.inferences += r.steps;
    s.energy_uj += r.energy_uj;
    switch (r.outcome) {
      case sim::Outcome::kSuccess:
        ++s.success;
        path += r.path_m;
        time += r.time_s;
        break;
      case sim::Outcome::kCollision:
        ++s.collision;
        break;
      case sim::Outcome::kTimeout:
        ++s.timeout;
        break;
    }
  }
  if (!results.empty()) s.success_rate = static_cast<double>(s.success) / results.size();
  if (s.success > 0) {
    s.mean_path_m_success = path / s.success;
    s.mean_time_s_success = time / s.success;
  }
  return s;
}

std::string FormatResultsCsv(const std::vector<sim::EpisodeResult>& results) {
  std::string out = "episode,outcome,steps,path_m,time_s,energy_uj\n";
  for (std::size_t n = 0; n < results.size(); ++n) {
    const sim::EpisodeResult& r = results[n];
    out += std::to_string(n) + "," + std::string(sim::OutcomeName(r.outcome)) + "," +
           std::to_string(r.steps) + "," + Num(r.path_m) + "," + Num(r.time_s) + "," +
           Num(r.energy_uj) + "\n";
  }
  return out;
}

std::string FormatSummaryJson(const EvalSummary& s, const std::string& extra_json) {
  nlohmann::ordered_json j;
  j["episodes"] = s.success + s.collision + s.timeout;
  j["success"] = s.success;
  j["collision"] = s.collision;
  j["timeout"] = s.timeout;
  j["success_rate"] = s.success_rate;
  j["mean_path_m_success"] = s.mean_path_m_success;
  j["mean_time_s_success"] = s.mean_time_s_success;
  j["inferences"] = s.inferences;
  if (s.energy_modelled && s.inferences > 0) {
    j["energy_uj_per_inference"] = s.energy_uj / static_cast<double>(s.inferences);
    j["energy_source"] =
        "modelled chip (emulator event counters x energy profile) + calibrated host (x86 and "
        "channel, SDDPG Table II), dynamic; the same total as loihi-emu's";
  } else {
    j["energy_uj_per_inference"] = nullptr;
    j["energy_source"] =
        s.energy_modelled ? "no inferences" : "not modelled (this backend has no energy model)";
  }
  if (!extra_json.empty()) {
    const nlohmann::ordered_json extra = nlohmann::ordered_json::parse(extra_json, nullptr, false);
    if (extra.is_object()) {
      for (const auto& [k, v] : extra.items()) j[k] = v;
    }
  }
  return j.dump(2) + "\n";
}

std::string RoutesSvg(const sim::World& world, const std::vector<sim::EpisodeSpec>& specs,
                      const std::vector<sim::EpisodeResult>& results) {
  const Canvas c = MakeCanvas(world, results);
  std::string out =
      SvgHeader(c, "nav-eval routes: " + std::to_string(results.size()) + " episodes");
  out += SvgSegments(world, c);
  for (std::size_t n = 0; n < results.size(); ++n) {
    const sim::EpisodeResult& r = results[n];
    out += "<polyline fill=\"none\" stroke-width=\"1\" stroke-opacity=\"0.7\" stroke=\"";
    out += OutcomeColour(r.outcome);
    out += "\" points=\"";
    // Thin the route to about 1 px steps; full routes make huge files.
    sim::Vec2 last{1e300, 1e300};
    for (std::size_t k = 0; k < r.route.size(); ++k) {
      const sim::Vec2& p = r.route[k];
      if (k + 1 < r.route.size() && std::hypot(p.x - last.x, p.y - last.y) * c.scale < 1.0) {
        continue;
      }
      out += Fixed(c.X(p.x), 1) + "," + Fixed(c.Y(p.y), 1) + " ";
      last = p;
    }
    out += "\"><title>episode " + std::to_string(n) + ": " +
           std::string(sim::OutcomeName(r.outcome)) + "</title></polyline>\n";
  }
  for (const sim::EpisodeSpec& s : specs) {
    out += "<circle cx=\"" + Fixed(c.X(s.start.x), 1) + "\" cy=\"" + Fixed(c.Y(s.start.y), 1) +
           "\" r=\"3\" fill=\"none\" stroke=\"#1f77b4\"/>\n";
    const double gx = c.X(s.goal.x), gy = c.Y(s.goal.y);
    out += "<path d=\"M" + Fixed(gx - 3, 1) + "," + Fixed(gy - 3, 1) + "L" + Fixed(gx + 3, 1) +
           "," + Fixed(gy + 3, 1) + "M" + Fixed(gx - 3, 1) + "," + Fixed(gy + 3, 1) + "L" +
           Fixed(gx + 3, 1) + "," + Fixed(gy - 3, 1) + "\" stroke=\"#9467bd\"/>\n";
  }
  const EvalSummary s = Summarize(results, false);
  out += "<text x=\"" + Fixed(c.margin, 1) + "\" y=\"" + Fixed(c.height() + 12, 1) + "\">success " +
         std::to_string(s.success) + " (green), collision " + std::to_string(s.collision) +
         " (red), timeout " + std::to_string(s.timeout) +
         " (orange); starts o, goals x</text>\n</svg>\n";
  return out;
}

std::string HeatmapSvg(const sim::World& world, const std::vector<sim::EpisodeResult>& results) {
  const Canvas c = MakeCanvas(world, results);
  // cell -> (routes crossing, of which successful); each route counts once per cell.
  std::map<std::pair<long, long>, std::pair<int, int>> cells;
  for (const sim::EpisodeResult& r : results) {
    std::vector<std::pair<long, long>> seen;
    for (const sim::Vec2& p : r.route) {
      seen.emplace_back(static_cast<long>(std::floor(p.x)), static_cast<long>(std::floor(p.y)));
    }
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
    for (const auto& cell : seen) {
      auto& [crossings, successes] = cells[cell];
      ++crossings;
      if (r.outcome == sim::Outcome::kSuccess) ++successes;
    }
  }
  std::string out = SvgHeader(c, "nav-eval success rate per 1 m cell");
  for (const auto& [cell, counts] : cells) {
    const double rate = static_cast<double>(counts.second) / counts.first;
    // Red (0) through yellow to green (1).
    const int red = static_cast<int>(std::lround(255 * std::min(1.0, 2 * (1 - rate))));
    const int green = static_cast<int>(std::lround(200 * std::min(1.0, 2 * rate)));
    char colour[16];
    std::snprintf(colour, sizeof colour, "#%02x%02x40", red, green);
    out += "<rect x=\"" + Fixed(c.X(cell.first), 1) + "\" y=\"" + Fixed(c.Y(cell.second + 1), 1) +
           "\" width=\"" + Fixed(c.scale, 1) + "\" height=\"" + Fixed(c.scale, 1) + "\" fill=\"" +
           colour + "\"><title>" + std::to_string(counts.second) + "/" +
           std::to_string(counts.first) + " routes through this cell succeeded</title></rect>\n";
  }
  out += SvgSegments(world, c);
  out += "<text x=\"" + Fixed(c.margin, 1) + "\" y=\"" + Fixed(c.height() + 12, 1) +
         "\">fraction of routes crossing each 1 m cell that reached their goal (red 0, green "
         "1)</text>\n</svg>\n";
  return out;
}

}  // namespace sddpg::nav
