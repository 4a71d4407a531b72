#include "nir_linear.h"

#include <algorithm>
#include <cmath>

namespace sddpg::formats::nir_detail {
namespace {

constexpr std::int64_t kMaxGeometry = 4096;  // kernel, stride, padding, dilation, image side

struct Tap {
  std::int64_t input;
  double weight;
};

class Composer {
 public:
  Composer(const std::string& file, const std::string& who, LinearMap* map)
      : file_(file), who_(who), map_(map) {}

  Status Invalid(const std::string& what) const {
    return InvalidArgumentError(file_ + ": " + who_ + ": " + what);
  }
  Status Unsupported(const std::string& what) const {
    return UnimplementedError(file_ + ": " + who_ + ": " + what);
  }

  // map := (taps, own bias) o map. `taps_of(o, &taps)` lists output o's inputs.
  template <typename TapsOf>
  Status Apply(std::int64_t outputs, std::vector<std::int64_t> shape, const TapsOf& taps_of,
               const std::vector<double>* own_bias) {
    const LinearMap& old = *map_;
    LinearMap next;
    next.shape = std::move(shape);
    next.cols = old.cols;
    next.has_matrix = old.has_matrix;
    next.float32_sources = old.float32_sources;
    next.notes = old.notes;
    next.source_name = old.source_name;
    next.rows.resize(static_cast<std::size_t>(outputs));
    next.bias.assign(static_cast<std::size_t>(outputs), 0.0);
    std::vector<double> acc(static_cast<std::size_t>(old.cols), 0.0);
    std::vector<char> mark(static_cast<std::size_t>(old.cols), 0);
    std::vector<std::int32_t> touched;
    std::vector<Tap> taps;
    std::int64_t entries = 0;
    for (std::int64_t o = 0; o < outputs; ++o) {
      taps.clear();
      taps_of(o, &taps);
      double b = own_bias != nullptr ? (*own_bias)[static_cast<std::size_t>(o)] : 0.0;
      touched.clear();
      for (const Tap& tap : taps) {
        const auto& row = old.rows[static_cast<std::size_t>(tap.input)];
        for (const auto& [col, value] : row) {
          if (!mark[static_cast<std::size_t>(col)]) {
            mark[static_cast<std::size_t>(col)] = 1;
            acc[static_cast<std::size_t>(col)] = 0.0;
            touched.push_back(col);
          }
          acc[static_cast<std::size_t>(col)] += tap.weight * value;
        }
        const double old_bias = old.bias[static_cast<std::size_t>(tap.input)];
        if (old_bias != 0.0) b += tap.weight * old_bias;
      }
      std::sort(touched.begin(), touched.end());
      auto& row = next.rows[static_cast<std::size_t>(o)];
      row.reserve(touched.size());
      for (std::int32_t col : touched) {
        row.emplace_back(col, acc[static_cast<std::size_t>(col)]);
        mark[static_cast<std::size_t>(col)] = 0;
      }
      next.bias[static_cast<std::size_t>(o)] = b;
      entries += static_cast<std::int64_t>(row.size());
      if (entries > kMaxElementsPerDataset) {
        return ResourceExhaustedError(
            file_ + ": " + who_ + ": the composed weights hold more than " +
            std::to_string(kMaxElementsPerDataset) + " non-zero entries (the limit)");
      }
    }
    *map_ = std::move(next);
    return OkStatus();
  }

  const Array* Find(const RawNode& node, const std::string& name) const {
    const auto it = node.params.find(name);
    return it == node.params.end() ? nullptr : &it->second;
  }

  // A per-axis integer parameter: absent -> `fallback`, one value -> every
  // axis (NIR and PyTorch allow a scalar), else exactly `axes` values.
  StatusOr<std::vector<std::int64_t>> Axes(const RawNode& node, const std::string& name, int axes,
                                           std::int64_t fallback, std::int64_t lo) const {
    const Array* a = Find(node, name);
    std::vector<std::int64_t> out(static_cast<std::size_t>(axes), fallback);
    if (a == nullptr) return out;
    if (a->size() != 1 && a->size() != axes) {
      return Invalid(name + " has shape " + ShapeText(a->shape) + ", expected 1 or " +
                     std::to_string(axes) + " values");
    }
    for (int i = 0; i < axes; ++i) {
      const double v = a->values[a->size() == 1 ? 0 : static_cast<std::size_t>(i)];
      if (!(v >= static_cast<double>(lo) && v <= static_cast<double>(kMaxGeometry)) ||
          v != std::floor(v)) {
        return Invalid(name + " = " + Num(v) + ", expected an integer in " + std::to_string(lo) +
                       ".." + std::to_string(kMaxGeometry));
      }
      out[static_cast<std::size_t>(i)] = static_cast<std::int64_t>(v);
    }
    return out;
  }

  // The (C, spatial...) shape the node reads: the tracked shape when it has
  // the right rank, else `channels` x the node's own input_shape.
  StatusOr<std::vector<std::int64_t>> InputShape(const RawNode& node, int spatial_axes,
                                                 std::int64_t channels) const {
    const LinearMap& m = *map_;
    std::vector<std::int64_t> shape;
    if (static_cast<int>(m.shape.size()) == spatial_axes + 1) {
      shape = m.shape;
    } else if (const Array* given = Find(node, "input_shape"); given != nullptr) {
      if (given->size() != spatial_axes && !(given->size() == spatial_axes + 1)) {
        return Invalid("input_shape has shape " + ShapeText(given->shape) + ", expected " +
                       std::to_string(spatial_axes) + " values");
      }
      if (given->size() == spatial_axes) shape.push_back(channels);
      for (double v : given->values) {
        if (!(v >= 1 && v <= static_cast<double>(kMaxGeometry)) || v != std::floor(v)) {
          return Invalid("input_shape holds " + Num(v) + ", expected positive integers");
        }
        shape.push_back(static_cast<std::int64_t>(v));
      }
    } else {
      return Invalid("its input has shape " + ShapeText(m.shape) + " and the node has no " +
                     "input_shape, so its (C, " + (spatial_axes == 1 ? "L" : "H, W") +
                     ") input cannot be known");
    }
    std::int64_t n = 1;
    for (std::int64_t d : shape) n *= d;
    if (n != m.size()) {
      return Invalid("reads a (C, " + std::string(spatial_axes == 1 ? "L" : "H, W") +
                     ") input of shape " + ShapeText(shape) + " = " + std::to_string(n) +
                     " values, but its input gives " + std::to_string(m.size()));
    }
    if (channels > 0 && shape[0] != channels) {
      return Invalid("its weight expects " + std::to_string(channels) +
                     " input channels, but the input has shape " + ShapeText(shape));
    }
    return shape;
  }

  Status Matrix(const RawNode& node) {
    const Array& weight = node.params.at("weight");
    if (weight.shape.size() != 2) {
      return Invalid("weight has shape " + ShapeText(weight.shape) + ", expected (out, in)");
    }
    const std::int64_t out = weight.shape[0], in = weight.shape[1];
    if (in != map_->size()) {
      return Invalid("weight has shape " + ShapeText(weight.shape) + ", so it takes " +
                     std::to_string(in) + " inputs, but '" + map_->source_name + "' gives " +
                     std::to_string(map_->size()));
    }
    std::vector<double> bias;
    const Array* b = Find(node, "bias");
    if (node.type == "Affine") {
      if (b->size() == 1 && out != 1) {
        bias.assign(static_cast<std::size_t>(out), b->values[0]);  // scalar broadcast
      } else if (b->shape.size() != 1 || b->size() != out) {
        return Invalid("bias has shape " + ShapeText(b->shape) + ", expected (" +
                       std::to_string(out) + ",) to match weight " + ShapeText(weight.shape));
      } else {
        bias = b->values;
      }
      map_->float32_sources = map_->float32_sources && b->float32;
    }
    map_->float32_sources = map_->float32_sources && weight.float32;
    map_->has_matrix = true;
    return Apply(
        out, {out},
        [&](std::int64_t o, std::vector<Tap>* taps) {
          for (std::int64_t j = 0; j < in; ++j) {
            const double w = weight.values[static_cast<std::size_t>(o * in + j)];
            if (w != 0.0) taps->push_back({j, w});
          }
        },
        node.type == "Affine" ? &bias : nullptr);
  }

  Status Scale(const RawNode& node) {
    const Array& scale = node.params.at("scale");
    const std::int64_t n = map_->size();
    if (scale.size() != n && scale.size() != 1) {
      return Invalid("scale has shape " + ShapeText(scale.shape) + " but its input has " +
                     std::to_string(n) + " values");
    }
    map_->float32_sources = map_->float32_sources && scale.float32;
    return Apply(
        n, map_->shape,
        [&](std::int64_t o, std::vector<Tap>* taps) {
          taps->push_back({o, scale.values[scale.size() == 1 ? 0 : static_cast<std::size_t>(o)]});
        },
        nullptr);
  }

  // Conv1d (one spatial axis) and Conv2d (two), PyTorch's cross-correlation:
  // out[co, y] = b[co] + sum W[co, ci, k] in[g Cin_g + ci, y s - p + k d].
  Status Conv(const RawNode& node, int axes) {
    const Array& weight = node.params.at("weight");
    if (static_cast<int>(weight.shape.size()) != axes + 2) {
      return Invalid("weight has shape " + ShapeText(weight.shape) + ", expected (C_out, C_in / " +
                     "groups, " + (axes == 1 ? "K" : "K_h, K_w") + ")");
    }
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> groups_v, Axes(node, "groups", 1, 1, 1));
    const std::int64_t groups = groups_v[0];
    const std::int64_t c_out = weight.shape[0], c_in_group = weight.shape[1];
    if (c_out % groups != 0) {
      return Invalid(std::to_string(c_out) + " output channels do not split into " +
                     std::to_string(groups) + " groups");
    }
    std::vector<std::int64_t> kernel(weight.shape.begin() + 2, weight.shape.end());
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> stride, Axes(node, "stride", axes, 1, 1));
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> padding, Axes(node, "padding", axes, 0, 0));
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> dilation, Axes(node, "dilation", axes, 1, 1));
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> in_shape,
                     InputShape(node, axes, c_in_group * groups));
    std::vector<std::int64_t> out_shape = {c_out};
    for (int a = 0; a < axes; ++a) {
      const std::int64_t span = dilation[a] * (kernel[a] - 1) + 1;
      const std::int64_t padded = in_shape[a + 1] + 2 * padding[a];
      if (padded < span) {
        return Invalid("its kernel spans " + std::to_string(span) + " values on axis " +
                       std::to_string(a) + ", more than the padded input's " +
                       std::to_string(padded));
      }
      out_shape.push_back((padded - span) / stride[a] + 1);
    }
    std::vector<double> bias(static_cast<std::size_t>(c_out), 0.0);
    if (const Array* b = Find(node, "bias"); b != nullptr) {
      if (b->size() != c_out && b->size() != 1) {
        return Invalid("bias has shape " + ShapeText(b->shape) + ", expected (" +
                       std::to_string(c_out) + ",)");
      }
      for (std::int64_t c = 0; c < c_out; ++c) {
        bias[static_cast<std::size_t>(c)] =
            b->values[b->size() == 1 ? 0 : static_cast<std::size_t>(c)];
      }
      map_->float32_sources = map_->float32_sources && b->float32;
    }
    map_->float32_sources = map_->float32_sources && weight.float32;
    map_->has_matrix = true;
    const std::int64_t h_in = in_shape[1], w_in = axes == 2 ? in_shape[2] : 1;
    const std::int64_t h_out = out_shape[1], w_out = axes == 2 ? out_shape[2] : 1;
    const std::int64_t kh = kernel[0], kw = axes == 2 ? kernel[1] : 1;
    const std::int64_t sh = stride[0], sw = axes == 2 ? stride[1] : 1;
    const std::int64_t ph = padding[0], pw = axes == 2 ? padding[1] : 0;
    const std::int64_t dh = dilation[0], dw = axes == 2 ? dilation[1] : 1;
    const std::int64_t per_group = c_out / groups;
    std::vector<double> out_bias(static_cast<std::size_t>(c_out * h_out * w_out));
    for (std::int64_t o = 0; o < static_cast<std::int64_t>(out_bias.size()); ++o) {
      out_bias[static_cast<std::size_t>(o)] = bias[static_cast<std::size_t>(o / (h_out * w_out))];
    }
    map_->notes.push_back(who_ + ": kernel " + ShapeText(weight.shape) + ", stride " +
                          ShapeText(stride) + ", padding " + ShapeText(padding) + ", dilation " +
                          ShapeText(dilation) + ", groups " + std::to_string(groups) + ", " +
                          ShapeText(in_shape) + " -> " + ShapeText(out_shape));
    return Apply(
        c_out * h_out * w_out, out_shape,
        [&](std::int64_t o, std::vector<Tap>* taps) {
          const std::int64_t co = o / (h_out * w_out);
          const std::int64_t y = (o / w_out) % h_out, x = o % w_out;
          const std::int64_t g = co / per_group;
          for (std::int64_t ci = 0; ci < c_in_group; ++ci) {
            const std::int64_t c = g * c_in_group + ci;
            for (std::int64_t i = 0; i < kh; ++i) {
              const std::int64_t yy = y * sh - ph + i * dh;
              if (yy < 0 || yy >= h_in) continue;
              for (std::int64_t j = 0; j < kw; ++j) {
                const std::int64_t xx = x * sw - pw + j * dw;
                if (xx < 0 || xx >= w_in) continue;
                const double w = weight.values[static_cast<std::size_t>(
                    ((co * c_in_group + ci) * kh + i) * kw + j)];
                if (w != 0.0) taps->push_back({(c * h_in + yy) * w_in + xx, w});
              }
            }
          }
        },
        &out_bias);
  }

  // SumPool2d and AvgPool2d (the average divides by the kernel area, padding
  // included, as PyTorch's default count_include_pad does).
  Status Pool(const RawNode& node, bool average) {
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> kernel, Axes(node, "kernel_size", 2, -1, 1));
    if (kernel[0] < 1) return Invalid("has no kernel_size");
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> stride, Axes(node, "stride", 2, kernel[0], 1));
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> padding, Axes(node, "padding", 2, 0, 0));
    ASSIGN_OR_RETURN(const std::vector<std::int64_t> in_shape, InputShape(node, 2, 0));
    const std::int64_t c = in_shape[0], h_in = in_shape[1], w_in = in_shape[2];
    std::vector<std::int64_t> out_shape = {c};
    for (int a = 0; a < 2; ++a) {
      const std::int64_t padded = in_shape[a + 1] + 2 * padding[a];
      if (padded < kernel[a]) {
        return Invalid("its kernel " + ShapeText(kernel) + " is larger than the padded input " +
                       ShapeText(in_shape));
      }
      out_shape.push_back((padded - kernel[a]) / stride[a] + 1);
    }
    const std::int64_t h_out = out_shape[1], w_out = out_shape[2];
    const double w = average ? 1.0 / static_cast<double>(kernel[0] * kernel[1]) : 1.0;
    map_->notes.push_back(who_ + ": kernel " + ShapeText(kernel) + ", stride " + ShapeText(stride) +
                          ", padding " + ShapeText(padding) + ", " + ShapeText(in_shape) + " -> " +
                          ShapeText(out_shape) + " folded into the next weights");
    return Apply(
        c * h_out * w_out, out_shape,
        [&](std::int64_t o, std::vector<Tap>* taps) {
          const std::int64_t ch = o / (h_out * w_out);
          const std::int64_t y = (o / w_out) % h_out, x = o % w_out;
          for (std::int64_t i = 0; i < kernel[0]; ++i) {
            const std::int64_t yy = y * stride[0] - padding[0] + i;
            if (yy < 0 || yy >= h_in) continue;
            for (std::int64_t j = 0; j < kernel[1]; ++j) {
              const std::int64_t xx = x * stride[1] - padding[1] + j;
              if (xx < 0 || xx >= w_in) continue;
              taps->push_back({(ch * h_in + yy) * w_in + xx, w});
            }
          }
        },
        nullptr);
  }

  // Flatten of dims start_dim..end_dim (per sample, negative from the end):
  // in row-major order the values keep their index, only the shape changes.
  Status Flatten(const RawNode& node) {
    std::vector<std::int64_t> shape = map_->shape;
    const int rank = static_cast<int>(shape.size());
    auto dim = [&](const char* name, std::int64_t fallback) -> std::int64_t {
      const Array* a = Find(node, name);
      if (a == nullptr || a->size() != 1) return fallback;
      const double v = a->values[0];
      if (!(std::fabs(v) <= 16) || v != std::floor(v)) return fallback;
      const auto d = static_cast<std::int64_t>(v);
      return d < 0 ? d + rank : d;
    };
    std::int64_t start = dim("start_dim", 0), end = dim("end_dim", rank - 1);
    // Sinabs and snnTorch may count a batch axis (spec/NIR.md): clamp.
    if (start >= rank || start < 0) start = 0;
    if (end >= rank || end < start) end = rank - 1;
    std::vector<std::int64_t> flat(shape.begin(), shape.begin() + start);
    std::int64_t n = 1;
    for (std::int64_t d = start; d <= end; ++d) n *= shape[static_cast<std::size_t>(d)];
    flat.push_back(n);
    flat.insert(flat.end(), shape.begin() + end + 1, shape.end());
    map_->shape = flat;
    return OkStatus();
  }

 private:
  std::string file_;
  std::string who_;
  LinearMap* map_;
};

}  // namespace

std::int64_t LinearMap::entries() const {
  std::int64_t n = 0;
  for (const auto& row : rows) n += static_cast<std::int64_t>(row.size());
  return n;
}

LinearMap IdentityMap(const std::vector<std::int64_t>& shape) {
  LinearMap map;
  map.shape = shape;
  std::int64_t n = 1;
  for (std::int64_t d : shape) n *= d;
  map.cols = n;
  map.rows.resize(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    map.rows[static_cast<std::size_t>(i)] = {{static_cast<std::int32_t>(i), 1.0}};
  }
  map.bias.assign(static_cast<std::size_t>(n), 0.0);
  return map;
}

bool IsLinearType(const std::string& type) {
  return type == "Affine" || type == "Linear" || type == "Scale" || type == "Conv1d" ||
         type == "Conv2d" || type == "SumPool2d" || type == "AvgPool2d" || type == "Flatten";
}

Status ApplyNode(const RawNode& node, const std::string& file, const std::string& who,
                 LinearMap* map) {
  Composer c(file, who, map);
  if (node.type == "Affine" || node.type == "Linear") return c.Matrix(node);
  if (node.type == "Scale") return c.Scale(node);
  if (node.type == "Conv1d") return c.Conv(node, 1);
  if (node.type == "Conv2d") return c.Conv(node, 2);
  if (node.type == "SumPool2d") return c.Pool(node, false);
  if (node.type == "AvgPool2d") return c.Pool(node, true);
  if (node.type == "Flatten") return c.Flatten(node);
  return c.Unsupported("is not a linear node");
}

std::vector<double> DenseMatrix(const LinearMap& map) {
  std::vector<double> dense(static_cast<std::size_t>(map.size() * map.cols), 0.0);
  for (std::int64_t r = 0; r < map.size(); ++r) {
    for (const auto& [col, value] : map.rows[static_cast<std::size_t>(r)]) {
      dense[static_cast<std::size_t>(r * map.cols + col)] = value;
    }
  }
  return dense;
}

}  // namespace sddpg::formats::nir_detail
