#include "sddpg/loihi_model/energy_profile.h"

#include <array>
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

}  // namespace

std::span<const EnergyProfile> EnergyProfiles() { return kEnergyProfiles; }
std::span<const BoardProfile> BoardProfiles() { return kBoardProfiles; }

StatusOr<const EnergyProfile*> FindEnergyProfile(std::string_view name) {
  return FindByName(EnergyProfiles(), name, "energy profile");
}

StatusOr<const BoardProfile*> FindBoardProfile(std::string_view name) {
  return FindByName(BoardProfiles(), name, "board profile");
}

}  // namespace sddpg::loihi
