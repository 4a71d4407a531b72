// What the binding files share: the Program handle and one Register
// function per concept (module.cc calls them in order).
#ifndef SDDPG_PYTHON_BINDINGS_H_
#define SDDPG_PYTHON_BINDINGS_H_

#include <memory>
#include <optional>
#include <string>

#include <pybind11/pybind11.h>

#include "sddpg/formats/lnet.h"
#include "sddpg/ir/san_model.h"
#include "sddpg/loihi_model/energy_profile.h"

namespace sddpg::python {

// sddpg_loihi.Program: an immutable compiled program, shared by the
// Emulators and Controllers made from it.
struct ProgramHandle {
  std::shared_ptr<const ir::Program> program;
  // The file it was read from, or what it was compiled from; reports name it.
  std::string name;
  // The compiler's report (CompileReportJson) for a program compiled in
  // this process; none for one read from a file.
  std::optional<std::string> compile_report_json;
};

// A checkpoint as the Python API takes it (compile's and verify's first
// argument): a path (NIR, .pt, or the weights pickle with `bias` the bias
// pickle), a (weights, bias) pair of paths, or numpy arrays, either a list of
// (W, b) pairs or the flat list [W0, b0, W1, b1, ...], W shaped (out, in).
// Read as `sddpgc compile` reads files (no `nir_dt_s`: a NIR graph's
// /node/metadata/dt, else 1e-4 s, as without --nir-dt); `*name` gets what reports call it.
ir::SanModel LoadModelArgument(pybind11::handle source, pybind11::handle bias, int timesteps,
                               const std::string& format, std::optional<double> nir_dt_s,
                               std::string* name);

// The energy profile named `name` ("sanafe", "davies2018"); ValueError
// naming the known ones otherwise.
const loihi::EnergyProfile* EnergyProfileOption(const std::string& name);

// json.loads(text): reports are built once in C++ and handed over as dicts,
// so they hold exactly what the CLIs write.
pybind11::object JsonToPython(const std::string& text);

void RegisterProgram(pybind11::module_& m);
void RegisterCompile(pybind11::module_& m);
void RegisterEmulator(pybind11::module_& m);
void RegisterController(pybind11::module_& m);
void RegisterVerify(pybind11::module_& m);

}  // namespace sddpg::python

#endif  // SDDPG_PYTHON_BINDINGS_H_
