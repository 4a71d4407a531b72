// sddpg_loihi.Program: load, save, bytes, summary.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "bindings.h"
#include "errors.h"
#include "sddpg/base/file_util.h"
#include "sddpg/compiler/program_summary.h"

namespace py = pybind11;

namespace sddpg::python {
namespace {

ProgramHandle FromBytes(std::span<const std::uint8_t> bytes, const std::string& name) {
  ir::Program program = ValueOrThrow(formats::ParseProgram(bytes, name));
  return ProgramHandle{std::make_shared<const ir::Program>(std::move(program)), name, std::nullopt};
}

ProgramHandle Load(const std::filesystem::path& file) {
  const std::string path = file.string();
  auto read = [&] {
    py::gil_scoped_release release;
    return formats::ReadProgramFile(path);
  }();
  return ProgramHandle{std::make_shared<const ir::Program>(ValueOrThrow(std::move(read))), path,
                       std::nullopt};
}

py::bytes ToBytes(const ProgramHandle& p) {
  const std::vector<std::uint8_t> bytes = ValueOrThrow(formats::SerializeProgram(*p.program));
  return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

std::uint32_t Timesteps(const ProgramHandle& p) {
  return p.program->schedule ? p.program->schedule->timesteps : 0;
}

std::string Repr(const ProgramHandle& p) {
  return "<sddpg_loihi.Program " + p.name + ": " + std::to_string(p.program->num_inputs) +
         " inputs, " + std::to_string(p.program->num_outputs) + " outputs, " +
         std::to_string(p.program->cores.size()) + " cores, T = " + std::to_string(Timesteps(p)) +
         ">";
}

}  // namespace

const loihi::EnergyProfile* EnergyProfileOption(const std::string& name) {
  return OptionOrThrow(loihi::FindEnergyProfile(name));
}

py::object JsonToPython(const std::string& text) {
  return py::module_::import("json").attr("loads")(text);
}

void RegisterProgram(py::module_& m) {
  py::class_<ProgramHandle>(m, "Program", R"doc(
A compiled Loihi program (.lnet): cores, axons, synapses and the epoch schedule.

Made by sddpg_loihi.compile(...), Program.load(path) or Program.from_bytes(data).
Immutable; Emulators and Controllers made from it share it. Picklable (as its
.lnet bytes), so it can be sent to worker processes.
)doc")
      .def_static("load", &Load, py::arg("path"), R"doc(
Reads a program from an .lnet file (as `loihi-emu run` does: verified, every
index range-checked; an untrusted file never crashes the process).

Raises FileNotFoundError when the file cannot be opened and ValueError (or
NotImplementedError for a newer schema) when it is not a valid program, with
the CLI's message.
)doc")
      .def_static(
          "from_bytes",
          [](const py::bytes& data, const std::string& name) {
            const std::string_view view = data;
            return FromBytes(
                std::span(reinterpret_cast<const std::uint8_t*>(view.data()), view.size()), name);
          },
          py::arg("data"), py::arg("name") = "<bytes>",
          "Parses the bytes of an .lnet file; `name` prefixes error messages.")
      .def(
          "save",
          [](const ProgramHandle& p, const std::filesystem::path& path) {
            ThrowIfError(formats::WriteProgramFile(path.string(), *p.program));
          },
          py::arg("path"), R"doc(
Writes the program to `path` (.lnet): the same bytes `sddpgc compile -o` writes.
The file is written to a temporary name and renamed, so a failed save leaves no
half-written file.
)doc")
      .def("to_bytes", &ToBytes, "The .lnet bytes, as save() would write them.")
      .def(
          "summary",
          [](const ProgramHandle& p) {
            return JsonToPython(compiler::ProgramSummaryJson(*p.program, p.name));
          },
          R"doc(
The program as a dict, the document `sddpgc inspect NET.lnet --json` prints:
"inputs", "outputs", "geometry", "layers" (scale, threshold, decays,
quantization error), "cores" (per core: chip, tile, compartments,
input_axons, output_axons, synapses, synapse_bits), "schedule" (T, epoch
length, windows, bias trains, resets) and "provenance".
)doc")
      .def_property_readonly(
          "compile_report",
          [](const ProgramHandle& p) -> py::object {
            if (!p.compile_report_json) return py::none();
            return JsonToPython(*p.compile_report_json);
          },
          "The compiler's resource report as a dict (`sddpgc compile --report`), or None for "
          "a program read from a file.")
      .def_property_readonly(
          "num_inputs", [](const ProgramHandle& p) { return p.program->num_inputs; },
          "Network inputs (24 for the SDDPG actor).")
      .def_property_readonly(
          "num_outputs", [](const ProgramHandle& p) { return p.program->num_outputs; },
          "Network outputs.")
      .def_property_readonly("timesteps", &Timesteps, "T, input timesteps per inference.")
      .def_property_readonly(
          "epoch_length",
          [](const ProgramHandle& p) {
            return p.program->schedule ? p.program->schedule->epoch_length : 0;
          },
          "Chip timesteps per inference (T plus the pipeline depth).")
      .def_property_readonly(
          "num_cores", [](const ProgramHandle& p) { return p.program->cores.size(); },
          "Cores the program occupies.")
      .def_property_readonly(
          "name", [](const ProgramHandle& p) { return p.name; },
          "The file it was read from, or what it was compiled from.")
      .def("__repr__", &Repr)
      .def(py::pickle([](const ProgramHandle& p) { return py::make_tuple(ToBytes(p), p.name); },
                      [](const py::tuple& state) {
                        if (state.size() != 2) ThrowValueError("Program: bad pickle state");
                        const std::string_view view = state[0].cast<py::bytes>();
                        return FromBytes(
                            std::span(reinterpret_cast<const std::uint8_t*>(view.data()),
                                      view.size()),
                            state[1].cast<std::string>());
                      }));
}

}  // namespace sddpg::python
