#include "sddpg/sim/world.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <numbers>

#include <tinyxml2.h>

#include "sddpg/base/file_util.h"

namespace sddpg::sim {
namespace {

// A world file is hand-written XML; anything near these sizes is an attack or
// a mistake, and the bounds keep memory proportional to the file.
constexpr std::uint64_t kMaxWorldFileBytes = 64ull << 20;
constexpr std::size_t kMaxSegments = 1u << 20;
constexpr int kMaxModelDepth = 32;

struct Pose2 {
  double x = 0, y = 0, yaw = 0;
  Vec2 Apply(Vec2 p) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {x + c * p.x - s * p.y, y + s * p.x + c * p.y};
  }
  Pose2 Compose(const Pose2& child) const {
    const Vec2 o = Apply({child.x, child.y});
    return {o.x, o.y, yaw + child.yaw};
  }
};

class Parser {
 public:
  explicit Parser(const std::string& source) : source_(source) {}

  Status Where(const tinyxml2::XMLElement* e, const std::string& what) const {
    return InvalidArgumentError(source_ + ":" + std::to_string(e->GetLineNum()) + ": <" +
                                e->Name() + ">: " + what);
  }

  // Whitespace-separated finite numbers: exactly `count` of them.
  Status Numbers(const tinyxml2::XMLElement* e, int count, double* out) const {
    const char* text = e->GetText();
    const std::string_view sv = text != nullptr ? text : "";
    std::size_t pos = 0;
    int n = 0;
    while (true) {
      while (pos < sv.size() && std::strchr(" \t\r\n", sv[pos]) != nullptr) ++pos;
      if (pos == sv.size()) break;
      std::size_t end = pos;
      while (end < sv.size() && std::strchr(" \t\r\n", sv[end]) == nullptr) ++end;
      const std::string_view token = sv.substr(pos, end - pos);
      if (n == count) {
        return Where(e, "expected " + std::to_string(count) + " numbers, found more (\"" +
                            std::string(token.substr(0, 32)) + "\")");
      }
      double v = 0;
      // from_chars refuses a leading '+', which SDF writers sometimes emit.
      const std::string_view digits = token.front() == '+' ? token.substr(1) : token;
      const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
      if (ec != std::errc() || ptr != digits.data() + digits.size() || !std::isfinite(v)) {
        return Where(
            e, "expected a finite number, found \"" + std::string(token.substr(0, 32)) + "\"");
      }
      out[n++] = v;
      pos = end;
    }
    if (n != count) {
      return Where(e, "expected " + std::to_string(count) + " numbers, found " + std::to_string(n));
    }
    return OkStatus();
  }

  Status ReadPose(const tinyxml2::XMLElement* parent, Pose2* pose) const {
    *pose = {};
    const tinyxml2::XMLElement* e = parent->FirstChildElement("pose");
    if (e == nullptr) return OkStatus();
    if (e->NextSiblingElement("pose") != nullptr) return Where(e, "more than one <pose>");
    const char* frame = e->Attribute("frame");
    if (frame == nullptr) frame = e->Attribute("relative_to");
    if (frame != nullptr && frame[0] != '\0') {
      return Status(StatusCode::kUnimplemented, source_ + ":" + std::to_string(e->GetLineNum()) +
                                                    ": <pose> relative to frame \"" + frame +
                                                    "\" is not supported (only the parent frame)");
    }
    double v[6];
    RETURN_IF_ERROR(Numbers(e, 6, v));
    // A tilted obstacle has a different ground footprint; refusing it is
    // better than silently using the wrong one.
    if (std::abs(v[3]) > 1e-6 || std::abs(v[4]) > 1e-6) {
      return Status(StatusCode::kUnimplemented,
                    source_ + ":" + std::to_string(e->GetLineNum()) +
                        ": <pose> with roll or pitch is not supported in 2-D (roll " +
                        std::to_string(v[3]) + ", pitch " + std::to_string(v[4]) + ")");
    }
    *pose = {v[0], v[1], v[5]};
    return OkStatus();
  }

  Status AddPolygon(const tinyxml2::XMLElement* e, const Pose2& frame,
                    const std::vector<Vec2>& points) {
    if (points.size() < 2) return Where(e, "needs at least 2 points");
    if (world_.segments.size() + points.size() > kMaxSegments) {
      return Status(StatusCode::kResourceExhausted,
                    source_ + ": more than " + std::to_string(kMaxSegments) + " segments");
    }
    const std::size_t n = points.size();
    // Gazebo closes polylines; two points make one segment, not a doubled one.
    const std::size_t edges = n == 2 ? 1 : n;
    for (std::size_t i = 0; i < edges; ++i) {
      world_.segments.push_back({frame.Apply(points[i]), frame.Apply(points[(i + 1) % n])});
    }
    return OkStatus();
  }

  Status Circle(const tinyxml2::XMLElement* shape, const Pose2& frame) {
    const tinyxml2::XMLElement* r = shape->FirstChildElement("radius");
    if (r == nullptr) return Where(shape, "missing <radius>");
    double radius = 0;
    RETURN_IF_ERROR(Numbers(r, 1, &radius));
    if (!(radius > 0)) return Where(r, "radius must be > 0");
    const double circumradius = radius / std::cos(std::numbers::pi / kCirclePolygonSides);
    std::vector<Vec2> points;
    for (int k = 0; k < kCirclePolygonSides; ++k) {
      const double a = 2 * std::numbers::pi * k / kCirclePolygonSides;
      points.push_back({circumradius * std::cos(a), circumradius * std::sin(a)});
    }
    return AddPolygon(shape, frame, points);
  }

  Status Geometry(const tinyxml2::XMLElement* geometry, const Pose2& frame,
                  const std::string& model) {
    for (const tinyxml2::XMLElement* g = geometry->FirstChildElement(); g != nullptr;
         g = g->NextSiblingElement()) {
      const std::string_view kind = g->Name();
      if (kind == "polyline") {
        std::vector<Vec2> points;
        for (const tinyxml2::XMLElement* p = g->FirstChildElement("point"); p != nullptr;
             p = p->NextSiblingElement("point")) {
          double xy[2];
          RETURN_IF_ERROR(Numbers(p, 2, xy));
          points.push_back({xy[0], xy[1]});
          if (points.size() > kMaxSegments) return Where(g, "too many points");
        }
        RETURN_IF_ERROR(AddPolygon(g, frame, points));
      } else if (kind == "box") {
        const tinyxml2::XMLElement* size = g->FirstChildElement("size");
        if (size == nullptr) return Where(g, "missing <size>");
        double s[3];
        RETURN_IF_ERROR(Numbers(size, 3, s));
        if (!(s[0] > 0 && s[1] > 0)) return Where(size, "box x and y sizes must be > 0");
        const double hx = s[0] / 2, hy = s[1] / 2;
        RETURN_IF_ERROR(AddPolygon(g, frame, {{hx, hy}, {-hx, hy}, {-hx, -hy}, {hx, -hy}}));
      } else if (kind == "cylinder" || kind == "sphere") {
        RETURN_IF_ERROR(Circle(g, frame));
      } else if (kind == "plane" || kind == "empty") {
        // The ground, or nothing: no obstacle in the plane of the lidar.
      } else {
        return Status(StatusCode::kUnimplemented,
                      source_ + ":" + std::to_string(g->GetLineNum()) + ": model \"" + model +
                          "\": collision geometry <" + std::string(kind) +
                          "> is not supported (polyline, box, cylinder, sphere, plane)");
      }
    }
    return OkStatus();
  }

  Status Model(const tinyxml2::XMLElement* model, const Pose2& parent, bool parent_static,
               int depth) {
    if (depth > kMaxModelDepth) return Where(model, "models nested too deeply");
    const char* name_attr = model->Attribute("name");
    if (name_attr == nullptr || name_attr[0] == '\0') {
      return Where(model, "missing name attribute");
    }
    const std::string name = name_attr;
    bool is_static = parent_static;
    if (const tinyxml2::XMLElement* s = model->FirstChildElement("static"); s != nullptr) {
      const std::string_view v = s->GetText() != nullptr ? s->GetText() : "";
      if (v == "true" || v == "1") {
        is_static = true;
      } else if (v == "false" || v == "0") {
        is_static = false;
      } else {
        return Where(s, "model \"" + name + "\": expected true/false/1/0, found \"" +
                            std::string(v.substr(0, 32)) + "\"");
      }
    }
    Pose2 local;
    RETURN_IF_ERROR(ReadPose(model, &local));
    const Pose2 model_pose = parent.Compose(local);
    for (const tinyxml2::XMLElement* nested = model->FirstChildElement("model"); nested != nullptr;
         nested = nested->NextSiblingElement("model")) {
      RETURN_IF_ERROR(Model(nested, model_pose, is_static, depth + 1));
    }
    if (!is_static) return OkStatus();  // moves: not part of the map
    const int first = static_cast<int>(world_.segments.size());
    for (const tinyxml2::XMLElement* link = model->FirstChildElement("link"); link != nullptr;
         link = link->NextSiblingElement("link")) {
      Pose2 link_local;
      RETURN_IF_ERROR(ReadPose(link, &link_local));
      const Pose2 link_pose = model_pose.Compose(link_local);
      for (const tinyxml2::XMLElement* c = link->FirstChildElement("collision"); c != nullptr;
           c = c->NextSiblingElement("collision")) {
        Pose2 c_local;
        RETURN_IF_ERROR(ReadPose(c, &c_local));
        const tinyxml2::XMLElement* geometry = c->FirstChildElement("geometry");
        if (geometry == nullptr) {
          return Where(c, "model \"" + name + "\": <collision> without <geometry>");
        }
        RETURN_IF_ERROR(Geometry(geometry, link_pose.Compose(c_local), name));
      }
    }
    const int count = static_cast<int>(world_.segments.size()) - first;
    if (count > 0) world_.models.push_back({name, first, count});
    return OkStatus();
  }

  StatusOr<World> Parse(std::string_view xml) {
    tinyxml2::XMLDocument doc;
    if (doc.Parse(xml.data(), xml.size()) != tinyxml2::XML_SUCCESS) {
      return InvalidArgumentError(source_ + ":" + std::to_string(doc.ErrorLineNum()) +
                                  ": malformed XML: " + doc.ErrorStr());
    }
    const tinyxml2::XMLElement* sdf = doc.FirstChildElement("sdf");
    if (sdf == nullptr) return InvalidArgumentError(source_ + ": no <sdf> root element");
    const char* version = sdf->Attribute("version");
    if (version == nullptr) return Where(sdf, "missing version attribute");
    const std::string_view v = version;
    if (v != "1.4" && v != "1.5" && v != "1.6") {
      return Status(StatusCode::kUnimplemented,
                    source_ + ":" + std::to_string(sdf->GetLineNum()) + ": SDF version \"" +
                        std::string(v.substr(0, 16)) + "\" is not supported (1.4 to 1.6)");
    }
    world_.source = source_;
    // A world file holds <world>s; a model file holds <model>s directly.
    for (const tinyxml2::XMLElement* w = sdf->FirstChildElement("world"); w != nullptr;
         w = w->NextSiblingElement("world")) {
      for (const tinyxml2::XMLElement* m = w->FirstChildElement("model"); m != nullptr;
           m = m->NextSiblingElement("model")) {
        RETURN_IF_ERROR(Model(m, {}, false, 0));
      }
    }
    for (const tinyxml2::XMLElement* m = sdf->FirstChildElement("model"); m != nullptr;
         m = m->NextSiblingElement("model")) {
      RETURN_IF_ERROR(Model(m, {}, false, 0));
    }
    if (!world_.segments.empty()) {
      world_.min = world_.max = world_.segments.front().a;
      for (const Segment& s : world_.segments) {
        for (const Vec2& p : {s.a, s.b}) {
          world_.min = {std::min(world_.min.x, p.x), std::min(world_.min.y, p.y)};
          world_.max = {std::max(world_.max.x, p.x), std::max(world_.max.y, p.y)};
        }
      }
    }
    return std::move(world_);
  }

 private:
  std::string source_;
  World world_;
};

}  // namespace

StatusOr<World> ParseWorldSdf(std::string_view xml, const std::string& source_name) {
  return Parser(source_name).Parse(xml);
}

StatusOr<World> ReadWorldFile(const std::string& path) {
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes, ReadFileBytes(path, kMaxWorldFileBytes));
  return ParseWorldSdf(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                       path);
}

double PointSegmentDistance(Vec2 p, const Segment& s) {
  const double dx = s.b.x - s.a.x, dy = s.b.y - s.a.y;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((p.x - s.a.x) * dx + (p.y - s.a.y) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(p.x - (s.a.x + t * dx), p.y - (s.a.y + t * dy));
}

}  // namespace sddpg::sim
