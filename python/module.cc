// The sddpg_loihi native module (sddpg_loihi._native): one Register
// function per concept, each in its own file with its .pyi stub beside it.
#include <pybind11/pybind11.h>

#include "bindings.h"

namespace sddpg::python {
void RegisterAllocationCounter(pybind11::module_& testing);
}  // namespace sddpg::python

PYBIND11_MODULE(_native, m) {
  m.doc() = "Native part of sddpg_loihi; import sddpg_loihi instead.";
  m.attr("__version__") = SDDPG_VERSION;
  sddpg::python::RegisterProgram(m);
  sddpg::python::RegisterCompile(m);
  sddpg::python::RegisterEmulator(m);
  sddpg::python::RegisterController(m);
  sddpg::python::RegisterVerify(m);
  pybind11::module_ testing = m.def_submodule("_testing", "Test hooks; not part of the API.");
  sddpg::python::RegisterAllocationCounter(testing);
}
