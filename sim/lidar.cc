#include "sddpg/sim/lidar.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace sddpg::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Segments are inserted into every cell their bounding box comes within this
// distance of, so a ray that crosses a cell corner within rounding error
// still meets the segment in a cell it visits.
constexpr double kInsertMargin = 1e-6;
// Bounds the grid's memory for worlds with a huge extent.
constexpr int kMaxCellsPerAxis = 2048;

double Cross(double ax, double ay, double bx, double by) { return ax * by - ay * bx; }

struct BeamTable {
  double c[kLidarBeams];
  double s[kLidarBeams];
  BeamTable() {
    for (int i = 0; i < kLidarBeams; ++i) {
      const double a = (i + 1) * 0.5 * std::numbers::pi / 180.0;
      c[i] = std::cos(a);
      s[i] = std::sin(a);
    }
  }
};
const BeamTable& Beams() {
  static const BeamTable table;
  return table;
}

}  // namespace

double RaySegmentDistance(Vec2 o, Vec2 d, const Segment& seg) {
  const double ex = seg.b.x - seg.a.x, ey = seg.b.y - seg.a.y;
  const double denom = Cross(d.x, d.y, ex, ey);
  // A ray along a segment's line touches it only at its ends, which the
  // neighbouring segments of a closed polygon report.
  if (std::abs(denom) < 1e-15) return kInf;
  const double ax = seg.a.x - o.x, ay = seg.a.y - o.y;
  const double t = Cross(ax, ay, ex, ey) / denom;
  const double u = Cross(ax, ay, d.x, d.y) / denom;
  if (t < 0 || u < 0 || u > 1) return kInf;
  return t;
}

SegmentIndex::SegmentIndex(const World& world, double cell_m) : segments_(world.segments) {
  if (segments_.empty()) return;
  const double extent = std::max(world.max.x - world.min.x, world.max.y - world.min.y);
  cell_ = std::max({cell_m, extent / (kMaxCellsPerAxis - 2), 1e-3});
  origin_ = {world.min.x - cell_, world.min.y - cell_};
  nx_ = static_cast<int>(std::floor((world.max.x - origin_.x) / cell_)) + 2;
  ny_ = static_cast<int>(std::floor((world.max.y - origin_.y) / cell_)) + 2;
  std::vector<std::vector<int>> cells(static_cast<std::size_t>(nx_) * ny_);
  for (int k = 0; k < static_cast<int>(segments_.size()); ++k) {
    const Segment& s = segments_[k];
    const double y_lo = std::min(s.a.y, s.b.y), y_hi = std::max(s.a.y, s.b.y);
    const int iy0 = CellY(y_lo - kInsertMargin), iy1 = CellY(y_hi + kInsertMargin);
    for (int iy = iy0; iy <= iy1; ++iy) {
      // The part of the segment inside this row of cells, then its x range.
      const double band_lo = std::max(y_lo, origin_.y + iy * cell_);
      const double band_hi = std::min(y_hi, origin_.y + (iy + 1) * cell_);
      double x_lo = std::min(s.a.x, s.b.x), x_hi = std::max(s.a.x, s.b.x);
      const double dy = s.b.y - s.a.y;
      if (std::abs(dy) > 1e-12 && band_lo <= band_hi) {
        const double xa = s.a.x + (band_lo - s.a.y) / dy * (s.b.x - s.a.x);
        const double xb = s.a.x + (band_hi - s.a.y) / dy * (s.b.x - s.a.x);
        x_lo = std::max(x_lo, std::min(xa, xb));
        x_hi = std::min(x_hi, std::max(xa, xb));
      }
      const int ix0 = CellX(x_lo - kInsertMargin), ix1 = CellX(x_hi + kInsertMargin);
      for (int ix = ix0; ix <= ix1; ++ix)
        cells[static_cast<std::size_t>(iy) * nx_ + ix].push_back(k);
    }
  }
  cell_start_.assign(cells.size() + 1, 0);
  for (std::size_t c = 0; c < cells.size(); ++c) {
    cell_start_[c + 1] = cell_start_[c] + static_cast<int>(cells[c].size());
  }
  cell_items_.reserve(cell_start_.back());
  for (const auto& c : cells) cell_items_.insert(cell_items_.end(), c.begin(), c.end());
}

int SegmentIndex::CellX(double x) const {
  return std::clamp(static_cast<int>(std::floor((x - origin_.x) / cell_)), 0, nx_ - 1);
}
int SegmentIndex::CellY(double y) const {
  return std::clamp(static_cast<int>(std::floor((y - origin_.y) / cell_)), 0, ny_ - 1);
}

double SegmentIndex::CastBruteForce(Vec2 o, Vec2 d, double max_range) const {
  double best = kInf;
  for (const Segment& s : segments_) best = std::min(best, RaySegmentDistance(o, d, s));
  return best <= max_range ? best : kInf;
}

double SegmentIndex::Cast(Vec2 o, Vec2 d, double max_range) const {
  if (nx_ == 0) return kInf;
  // Clip the ray to the grid's box (slab method); every segment lies inside.
  const double x0 = origin_.x, x1 = origin_.x + nx_ * cell_;
  const double y0 = origin_.y, y1 = origin_.y + ny_ * cell_;
  double t_enter = 0, t_leave = max_range;
  for (int axis = 0; axis < 2; ++axis) {
    const double p = axis == 0 ? o.x : o.y, v = axis == 0 ? d.x : d.y;
    const double lo = axis == 0 ? x0 : y0, hi = axis == 0 ? x1 : y1;
    if (v == 0) {
      if (p < lo || p > hi) return kInf;
    } else {
      double ta = (lo - p) / v, tb = (hi - p) / v;
      if (ta > tb) std::swap(ta, tb);
      t_enter = std::max(t_enter, ta);
      t_leave = std::min(t_leave, tb);
    }
  }
  if (t_enter > t_leave) return kInf;
  const double px = o.x + t_enter * d.x, py = o.y + t_enter * d.y;
  int ix = CellX(px), iy = CellY(py);
  const int step_x = d.x > 0 ? 1 : -1, step_y = d.y > 0 ? 1 : -1;
  const double delta_x = d.x != 0 ? cell_ / std::abs(d.x) : kInf;
  const double delta_y = d.y != 0 ? cell_ / std::abs(d.y) : kInf;
  // Ray parameter (from o) at which it crosses the next vertical/horizontal
  // cell boundary.
  double next_x = kInf, next_y = kInf;
  if (d.x != 0) {
    const double bx = origin_.x + (ix + (d.x > 0 ? 1 : 0)) * cell_;
    next_x = (bx - o.x) / d.x;
  }
  if (d.y != 0) {
    const double by = origin_.y + (iy + (d.y > 0 ? 1 : 0)) * cell_;
    next_y = (by - o.y) / d.y;
  }
  double best = kInf;
  while (true) {
    const std::size_t c = static_cast<std::size_t>(iy) * nx_ + ix;
    for (int k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
      best = std::min(best, RaySegmentDistance(o, d, segments_[cell_items_[k]]));
    }
    const double t_exit = std::min(next_x, next_y);
    if (best <= t_exit || t_exit > t_leave) break;
    if (next_x < next_y) {
      ix += step_x;
      next_x += delta_x;
      if (ix < 0 || ix >= nx_) break;
    } else {
      iy += step_y;
      next_y += delta_y;
      if (iy < 0 || iy >= ny_) break;
    }
  }
  return best <= max_range ? best : kInf;
}

double SegmentIndex::NearestWithin(Vec2 p, double radius) const {
  if (nx_ == 0) return kInf;
  const int ix0 = CellX(p.x - radius), ix1 = CellX(p.x + radius);
  const int iy0 = CellY(p.y - radius), iy1 = CellY(p.y + radius);
  double best = kInf;
  for (int iy = iy0; iy <= iy1; ++iy) {
    for (int ix = ix0; ix <= ix1; ++ix) {
      const std::size_t c = static_cast<std::size_t>(iy) * nx_ + ix;
      for (int k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
        best = std::min(best, PointSegmentDistance(p, segments_[cell_items_[k]]));
      }
    }
  }
  return best < radius ? best : kInf;
}

void Lidar::Scan(const Pose& pose, Xoshiro256* rng, std::array<double, kLidarBeams>* ranges) const {
  const BeamTable& beams = Beams();
  const double cy = std::cos(pose.yaw), sy = std::sin(pose.yaw);
  const Vec2 o{pose.x, pose.y};
  for (int i = 0; i < kLidarBeams; ++i) {
    const Vec2 d{cy * beams.c[i] - sy * beams.s[i], sy * beams.c[i] + cy * beams.s[i]};
    double r = index_->Cast(o, d, config_.max_range_m);
    if (!std::isfinite(r)) r = config_.max_range_m;
    if (config_.noise_sd_m > 0) r += config_.noise_sd_m * rng->NextGaussian();
    (*ranges)[i] = std::clamp(r, config_.min_range_m, config_.max_range_m);
  }
}

std::array<double, kLidarChunks> ChunkMedians(const std::array<double, kLidarBeams>& ranges) {
  std::array<double, kLidarChunks> out;
  for (int c = 0; c < kLidarChunks; ++c) {
    std::array<double, kBeamsPerChunk> chunk;
    std::copy_n(ranges.begin() + c * kBeamsPerChunk, kBeamsPerChunk, chunk.begin());
    std::sort(chunk.begin(), chunk.end());
    out[c] = 0.5 * (chunk[kBeamsPerChunk / 2 - 1] + chunk[kBeamsPerChunk / 2]);
  }
  return out;
}

std::array<double, kScanInputs> FrontChunks(const std::array<double, kLidarChunks>& chunks) {
  std::array<double, kScanInputs> out;
  for (int k = 0; k < kScanInputs; ++k) out[k] = chunks[kFrontChunkOrder[k]];
  return out;
}

}  // namespace sddpg::sim
