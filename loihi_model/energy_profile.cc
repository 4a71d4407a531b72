#include "sddpg/loihi_model/energy_profile.h"

#include <array>
#include <charconv>
#include <cmath>
#include <string>

namespace sddpg::loihi {
namespace {

constexpr std::array<EnergyProfile, 2> kEnergyProfiles = {kDavies2018Profile, kSanafeProfile};
constexpr std::array<BoardProfile, 2> kBoardProfiles = {kKapohoBayBoard, kNahuku32Board};

template <typename T>
StatusOr<const T*> FindByName(std::span<const T> all, std::string_view name,
                              std::string_view kind) {
  std::string known;
  for (const T& p : all) {
    if (p.name == name) return &p;
    if (!known.empty()) known += ", ";
    known += p.name;
  }
  return NotFoundError("unknown " + std::string(kind) + " '" + std::string(name) +
                       "'; known: " + known);
}

std::string Number(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

}  // namespace

std::string BarrierCurveText(const BarrierCurve& curve) {
  const std::span<const BarrierPoint> pts = curve.used();
  if (pts.empty()) return "none";
  if (curve.shape == BarrierShape::kLinear && pts.size() == 2) {
    return "linear " + std::to_string(pts[0].tiles) + ".." + std::to_string(pts[1].tiles) +
           " tiles: " + Number(pts[0].ns.value) + ".." + Number(pts[1].ns.value) + " ns";
  }
  std::string out = curve.shape == BarrierShape::kSteps ? "steps {" : "linear through {";
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (i > 0) out += ", ";
    out += std::to_string(pts[i].tiles) + ": " + Number(pts[i].ns.value);
  }
  return out + "} ns by tiles";
}

Status ValidateBarrierCurve(std::string_view profile, const BarrierCurve& curve) {
  const auto bad = [&](const std::string& what) {
    return InvalidArgumentError("energy profile '" + std::string(profile) + "': barrier " + what);
  };
  if (curve.count < 1 || curve.count > kMaxBarrierPoints) {
    return bad("has " + std::to_string(curve.count) + " points; expected 1.." +
               std::to_string(kMaxBarrierPoints));
  }
  const std::span<const BarrierPoint> pts = curve.used();
  if (pts[0].tiles != 1) {
    return bad("starts at " + std::to_string(pts[0].tiles) + " tiles; expected 1");
  }
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (i > 0 && pts[i].tiles <= pts[i - 1].tiles) {
      return bad("point " + std::to_string(i) + " (" + std::to_string(pts[i].tiles) +
                 " tiles) is not above the previous one; expected ascending tile counts");
    }
    if (!std::isfinite(pts[i].ns.value) || pts[i].ns.value < 0.0) {
      return bad("point " + std::to_string(i) + " latency " + Number(pts[i].ns.value) +
                 " ns; expected finite and >= 0");
    }
  }
  return OkStatus();
}

std::span<const EnergyProfile> EnergyProfiles() { return kEnergyProfiles; }
std::span<const BoardProfile> BoardProfiles() { return kBoardProfiles; }

StatusOr<const EnergyProfile*> FindEnergyProfile(std::string_view name) {
  return FindByName(EnergyProfiles(), name, "energy profile");
}

StatusOr<const BoardProfile*> FindBoardProfile(std::string_view name) {
  return FindByName(BoardProfiles(), name, "board profile");
}

}  // namespace sddpg::loihi
