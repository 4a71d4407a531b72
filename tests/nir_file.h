// Test helper: NIR files written with the HDF5 C API in NIR's layout (root
// `version`, /node NIRGraph, /node/nodes/<name>/{type, parameters},
// /node/edges (E, 2) strings), so the reader is checked against files it did
// not write.
#ifndef SDDPG_TESTS_NIR_FILE_H_
#define SDDPG_TESTS_NIR_FILE_H_

#include <hdf5.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace sddpg {
using Edges = std::vector<std::pair<std::string, std::string>>;
namespace testing {

inline constexpr double kDt = 1e-4;

// Writes HDF5 objects at absolute paths, creating the groups on the way.
class H5File {
 public:
  explicit H5File(const std::string& path) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    file_ = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    lcpl_ = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(lcpl_, 1);
    EXPECT_GE(file_, 0) << path;
  }
  ~H5File() {
    H5Pclose(lcpl_);
    H5Fclose(file_);
  }

  void Group(const std::string& path) {
    const hid_t g = H5Gcreate2(file_, path.c_str(), lcpl_, H5P_DEFAULT, H5P_DEFAULT);
    EXPECT_GE(g, 0) << path;
    H5Gclose(g);
  }

  void Strings(const std::string& path, const std::vector<std::string>& values,
               std::vector<hsize_t> dims) {
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, H5T_VARIABLE);
    H5Tset_cset(type, H5T_CSET_UTF8);
    const hid_t space = dims.empty()
                            ? H5Screate(H5S_SCALAR)
                            : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    const hid_t d = H5Dcreate2(file_, path.c_str(), type, space, lcpl_, H5P_DEFAULT, H5P_DEFAULT);
    std::vector<const char*> p;
    for (const auto& v : values) p.push_back(v.c_str());
    EXPECT_GE(H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()), 0) << path;
    H5Dclose(d);
    H5Sclose(space);
    H5Tclose(type);
  }
  void String(const std::string& path, const std::string& value) { Strings(path, {value}, {}); }

  template <typename T>
  void Numbers(const std::string& path, const std::vector<T>& values, std::vector<hsize_t> dims,
               hid_t file_type, hid_t mem_type, bool gzip = false) {
    const hid_t space = dims.empty()
                            ? H5Screate(H5S_SCALAR)
                            : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    if (gzip) {
      H5Pset_chunk(dcpl, static_cast<int>(dims.size()), dims.data());
      H5Pset_deflate(dcpl, 6);
    }
    const hid_t d = H5Dcreate2(file_, path.c_str(), file_type, space, lcpl_, dcpl, H5P_DEFAULT);
    EXPECT_GE(H5Dwrite(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), 0) << path;
    H5Dclose(d);
    H5Pclose(dcpl);
    H5Sclose(space);
  }
  void Floats(const std::string& path, const std::vector<float>& v, std::vector<hsize_t> dims,
              bool gzip = false) {
    Numbers(path, v, dims, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, gzip);
  }
  void Doubles(const std::string& path, const std::vector<double>& v, std::vector<hsize_t> dims) {
    Numbers(path, v, dims, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE);
  }
  void Ints(const std::string& path, const std::vector<std::int64_t>& v) {
    Numbers(path, v, {v.size()}, H5T_STD_I64LE, H5T_NATIVE_INT64);
  }

 private:
  hid_t file_ = -1;
  hid_t lcpl_ = -1;
};

// NIR nodes in the layout nir.write produces.
class NirFile : public H5File {
 public:
  explicit NirFile(const std::string& path, const std::string& version = "0.2.0") : H5File(path) {
    if (!version.empty()) String("/version", version);
    Graph("/node");
  }
  void Graph(const std::string& g) {
    String(g + "/type", "NIRGraph");
    Group(g + "/nodes");
  }
  void Io(const std::string& g, const std::string& name, const std::string& type, std::int64_t n) {
    String(g + "/nodes/" + name + "/type", type);
    Ints(g + "/nodes/" + name + "/shape", {n});
  }
  void Affine(const std::string& g, const std::string& name, const std::vector<float>& w,
              const std::vector<float>& b, bool gzip = false) {
    const std::string p = g + "/nodes/" + name;
    String(p + "/type", "Affine");
    Floats(p + "/weight", w, {b.size(), w.size() / b.size()}, gzip);
    Floats(p + "/bias", b, {b.size()}, gzip);
  }
  void Linear(const std::string& g, const std::string& name, const std::vector<float>& w,
              hsize_t out) {
    const std::string p = g + "/nodes/" + name;
    String(p + "/type", "Linear");
    Floats(p + "/weight", w, {out, w.size() / out});
  }
  // All neurons alike; `v_leak`, `v_reset` default to 0.
  void CubaLif(const std::string& g, const std::string& name, hsize_t n, double tau_syn,
               double tau_mem, double r, double w_in, double vth, double v_leak = 0,
               double v_reset = 0) {
    const std::string p = g + "/nodes/" + name;
    String(p + "/type", "CubaLIF");
    auto fill = [n](double v) { return std::vector<double>(n, v); };
    Doubles(p + "/tau_syn", fill(tau_syn), {n});
    Doubles(p + "/tau_mem", fill(tau_mem), {n});
    Doubles(p + "/r", fill(r), {n});
    Doubles(p + "/w_in", fill(w_in), {n});
    Doubles(p + "/v_threshold", fill(vth), {n});
    Doubles(p + "/v_leak", fill(v_leak), {n});
    Doubles(p + "/v_reset", fill(v_reset), {n});
  }
  // snnTorch's Synaptic export, float32 as numpy leaves it: tau = dt/(1-a),
  // r = tau_mem/dt, w_in = tau_syn/dt.
  void SnnTorchSynaptic(const std::string& g, const std::string& name, hsize_t n, float alpha,
                        float beta, float vth) {
    const std::string p = g + "/nodes/" + name;
    String(p + "/type", "CubaLIF");
    const float tau_syn = static_cast<float>(kDt / (1.0f - alpha));
    const float tau_mem = static_cast<float>(kDt / (1.0f - beta));
    auto fill = [n](float v) { return std::vector<float>(n, v); };
    Floats(p + "/tau_syn", fill(tau_syn), {n});
    Floats(p + "/tau_mem", fill(tau_mem), {n});
    Floats(p + "/r", fill(static_cast<float>(tau_mem / kDt)), {n});
    Floats(p + "/w_in", fill(static_cast<float>(tau_syn / kDt)), {n});
    Floats(p + "/v_threshold", fill(vth), {n});
    Floats(p + "/v_leak", fill(0.0f), {n});
  }
  void Edges(const std::string& g, const sddpg::Edges& edges) {
    std::vector<std::string> flat;
    for (const auto& [a, b] : edges) {
      flat.push_back(a);
      flat.push_back(b);
    }
    Strings(g + "/edges", flat, {edges.size(), 2});
  }
};

}  // namespace testing
}  // namespace sddpg

#endif  // SDDPG_TESTS_NIR_FILE_H_
