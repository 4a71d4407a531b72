#include "sddpg/formats/lnet.h"

#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

#include "flatbuffers/flatbuffers.h"
#include "sddpg/base/file_util.h"
#include "sddpg/base/text_format.h"
#include "sddpg/loihi_model/chip.h"
#include "sddpg/loihi_model/synapse_memory.h"

namespace sddpg::formats {
namespace {

namespace fb = ::flatbuffers;
namespace lnet = ::sddpg::lnet;
using ir::kLnetFileIdentifier;
using ir::kLnetSchemaVersion;
using ir::kMaxEpochLength;

// ------------------------------------------------------------- aliasing bound
//
// The Verifier proves that every offset lands inside the buffer, but not that
// distinct offsets point at distinct data: a small file can name one large
// vector from a million tables and unpack to gigabytes. Each object of a
// well-formed buffer occupies at least the bytes counted here (vtables, which
// may be shared, are not counted), so the sum over the object graph can only
// exceed the buffer size when the graph shares data. Such files are refused
// before UnPack; no writer produces them.
class FootprintBound {
 public:
  explicit FootprintBound(std::uint64_t limit) : limit_(limit) {}

  bool Program(const lnet::Program& p) {
    Table();
    if (p.geometry() != nullptr) Table();
    if (!Vec(p.cores())) return false;
    if (p.cores() != nullptr) {
      for (const lnet::Core* c : *p.cores()) {
        if (!Core(*c)) return false;
      }
    }
    if (!Tables(p.input_ports()) || !Tables(p.output_ports())) return false;
    if (const lnet::EpochSchedule* s = p.schedule(); s != nullptr) {
      Table();
      if (!Tables(s->bias_trains()) || !Tables(s->resets())) return false;
    }
    if (!Vec(p.layers())) return false;
    if (p.layers() != nullptr) {
      for (const lnet::LayerQuantization* l : *p.layers()) {
        Table();
        if (!Str(l->name()) || !Vec(l->neuron_scales())) return false;
      }
    }
    if (const lnet::Provenance* pr = p.provenance(); pr != nullptr) {
      Table();
      if (!Strs(pr->source_files()) || !Str(pr->source_format()) || !Strs(pr->conversions()) ||
          !Str(pr->compiler()) || !Strs(pr->compiler_options())) {
        return false;
      }
    }
    return used_ <= limit_;
  }

 private:
  bool Add(std::uint64_t n) {
    used_ += n;
    return used_ <= limit_;
  }
  bool Table() { return Add(sizeof(fb::soffset_t)); }
  template <typename T>
  bool Vec(const fb::Vector<T>* v) {
    return v == nullptr || Add(sizeof(fb::uoffset_t) + std::uint64_t{v->size()} * sizeof(T));
  }
  template <typename T>
  bool Vec(const fb::Vector<const T*>* v) {  // vectors of structs
    return v == nullptr || Add(sizeof(fb::uoffset_t) + std::uint64_t{v->size()} * sizeof(T));
  }
  bool Str(const fb::String* s) {
    return s == nullptr || Add(sizeof(fb::uoffset_t) + std::uint64_t{s->size()} + 1);
  }
  bool Strs(const fb::Vector<fb::Offset<fb::String>>* v) {
    if (!Vec(v)) return false;
    if (v != nullptr) {
      for (const fb::String* s : *v) {
        if (!Str(s)) return false;
      }
    }
    return true;
  }
  // A vector of tables that hold only scalars and structs.
  template <typename T>
  bool Tables(const fb::Vector<fb::Offset<T>>* v) {
    return Vec(v) && (v == nullptr || Add(std::uint64_t{v->size()} * sizeof(fb::soffset_t)));
  }
  bool Core(const lnet::Core& c) {
    Table();
    return Vec(c.profiles()) && Vec(c.compartment_profile()) && Vec(c.axon_synapse_offset()) &&
           Vec(c.axon_format()) && Vec(c.synapses()) && Vec(c.out_axon_offset()) &&
           Vec(c.out_axons()) && Tables(c.slices()) && Vec(c.pop_tables()) &&
           Vec(c.pop_row_offset()) && Vec(c.pop_synapses()) && Vec(c.pop_axons()) &&
           Vec(c.out_axon_atom());
  }

  std::uint64_t limit_;
  std::uint64_t used_ = 0;
};

// Reads schema_version from the root table, verifying only what that read
// touches, so that a newer file is named as such even if its layout has
// grown beyond what this reader's Verifier accepts.
bool PeekSchemaVersion(const std::uint8_t* data, std::size_t size, std::uint32_t* version) {
  fb::Verifier::Options opts;
  opts.max_depth = 2;
  opts.max_tables = 1;
  fb::Verifier v(data, size, opts);
  const fb::uoffset_t root = v.VerifyOffset(0);
  if (root == 0) return false;
  const auto* table = reinterpret_cast<const fb::Table*>(data + root);
  if (!table->VerifyTableStart(v) ||
      !table->VerifyField<std::uint32_t>(v, lnet::Program::VT_SCHEMA_VERSION,
                                         sizeof(std::uint32_t))) {
    return false;
  }
  *version = table->GetField<std::uint32_t>(lnet::Program::VT_SCHEMA_VERSION, 0);
  return true;
}

std::string Printable(const std::uint8_t* p, std::size_t n) {
  std::string out;
  for (std::size_t i = 0; i < n; ++i) {
    if (p[i] >= 0x20 && p[i] < 0x7F && p[i] != '"' && p[i] != '\\') {
      out += static_cast<char>(p[i]);
    } else {
      static constexpr char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[p[i] >> 4];
      out += kHex[p[i] & 0xF];
    }
  }
  return out;
}

// A generous upper bound on the packed size, to refuse programs that do not
// fit a flatbuffer (2 GiB) before the builder would abort on them.
std::uint64_t PackedSizeBound(const Program& p) {
  std::uint64_t n = 4096;
  for (const auto& c : p.cores) {
    n += 256 + c->profiles.size() * sizeof(lnet::CompartmentProfile) +
         c->compartment_profile.size() + c->axon_synapse_offset.size() * 4 +
         c->axon_format.size() * sizeof(lnet::SynapseFormat) +
         c->synapses.size() * sizeof(lnet::Synapse) + c->out_axon_offset.size() * 4 +
         c->out_axons.size() * sizeof(lnet::AxonTarget) + c->slices.size() * 64 +
         c->pop_tables.size() * sizeof(lnet::PopulationTable) + c->pop_row_offset.size() * 4 +
         c->pop_synapses.size() * sizeof(lnet::Synapse) +
         c->pop_axons.size() * sizeof(lnet::PopulationAxon) + c->out_axon_atom.size() * 2;
  }
  n += (p.input_ports.size() + p.output_ports.size()) * 64;
  if (p.schedule) n += (p.schedule->bias_trains.size() + p.schedule->resets.size()) * 64;
  for (const auto& l : p.layers) n += 256 + l->name.size() + l->neuron_scales.size() * 4;
  if (p.provenance) {
    const auto& pr = *p.provenance;
    n += 256 + pr.source_format.size() + pr.compiler.size();
    for (const auto* v : {&pr.source_files, &pr.conversions, &pr.compiler_options}) {
      for (const auto& s : *v) n += 16 + s.size();
    }
  }
  return n;
}

}  // namespace

StatusOr<std::vector<std::uint8_t>> SerializeProgram(const Program& program) {
  RETURN_IF_ERROR(ir::ValidateProgram(program));
  const std::uint64_t bound = PackedSizeBound(program);
  if (bound >= FLATBUFFERS_MAX_BUFFER_SIZE) {
    return ResourceExhaustedError(Cat("program needs up to ", bound,
                                      " bytes, more than an lnet file can hold (",
                                      FLATBUFFERS_MAX_BUFFER_SIZE, ")"));
  }
  fb::FlatBufferBuilder builder(static_cast<std::size_t>(std::min<std::uint64_t>(bound, 1 << 20)));
  // Writing fields equal to their defaults keeps old files meaning the same
  // even if a default ever changes, and guarantees schema_version is present.
  builder.ForceDefaults(true);
  const auto root = lnet::Program::Pack(builder, &program);
  lnet::FinishProgramBuffer(builder, root);
  std::uint8_t* buf = builder.GetBufferPointer();
  auto* table = fb::GetMutableRoot<fb::Table>(buf);
  if (!table->SetField<std::uint32_t>(lnet::Program::VT_SCHEMA_VERSION,
                                      ir::WrittenSchemaVersion(program))) {
    return InternalError("lnet writer: schema_version field missing from the packed program");
  }
  return std::vector<std::uint8_t>(buf, buf + builder.GetSize());
}

Status WriteProgramFile(const std::string& path, const Program& program) {
  auto bytes = SerializeProgram(program);
  if (!bytes.ok()) return bytes.status().WithContext(path);
  return WriteFileAtomically(path, *bytes);
}

StatusOr<Program> ParseProgram(std::span<const std::uint8_t> bytes,
                               const std::string& source_name) {
  const std::string& where = source_name;
  constexpr std::size_t kHeader = sizeof(fb::uoffset_t) + fb::kFileIdentifierLength;
  if (bytes.size() < kHeader) {
    return OutOfRangeError(Cat(where, ": truncated: ", bytes.size(),
                               " bytes is too short for an lnet file (at least ", kHeader, ")"));
  }
  if (bytes.size() >= FLATBUFFERS_MAX_BUFFER_SIZE) {
    return ResourceExhaustedError(Cat(where, ": ", bytes.size(),
                                      " bytes is over the flatbuffers limit of ",
                                      FLATBUFFERS_MAX_BUFFER_SIZE, " bytes"));
  }
  if (!lnet::ProgramBufferHasIdentifier(bytes.data())) {
    return InvalidArgumentError(
        Cat(where, ": not an lnet file (identifier \"",
            Printable(bytes.data() + sizeof(fb::uoffset_t), fb::kFileIdentifierLength),
            "\", expected \"", ir::kLnetFileIdentifier, "\")"));
  }

  // flatbuffers reads scalars in place; a buffer that is not 8-byte aligned
  // (doubles, uint64) is copied so that those reads are aligned.
  std::vector<std::uint64_t> aligned;
  const std::uint8_t* data = bytes.data();
  if (reinterpret_cast<std::uintptr_t>(data) % alignof(std::uint64_t) != 0) {
    aligned.resize((bytes.size() + 7) / 8);
    std::memcpy(aligned.data(), bytes.data(), bytes.size());
    data = reinterpret_cast<const std::uint8_t*>(aligned.data());
  }
  const std::size_t size = bytes.size();

  std::uint32_t version = 0;
  if (!PeekSchemaVersion(data, size, &version)) {
    return DataLossError(
        Cat(where, ": corrupt or truncated lnet file (cannot read the root table)"));
  }
  if (version == 0) {
    return DataLossError(Cat(where, ": schema_version is missing (0)"));
  }
  if (version > ir::kLnetSchemaVersion) {
    return UnimplementedError(Cat(where, ": schema version ", version,
                                  " is newer than this reader's ", ir::kLnetSchemaVersion));
  }

  fb::Verifier::Options opts;
  opts.max_depth = 16;  // the schema nests 5 deep (Program/cores/Core/slices/NeuronSlice)
  // Every table takes at least 4 bytes, so more tables than that means the
  // graph shares tables, which only a hand-crafted file does.
  opts.max_tables = static_cast<fb::uoffset_t>(size / sizeof(fb::soffset_t) + 1);
  opts.check_alignment = true;
  fb::Verifier verifier(data, size, opts);
  if (!lnet::VerifyProgramBuffer(verifier)) {
    return DataLossError(
        Cat(where, ": corrupt or truncated lnet file (flatbuffers verification failed)"));
  }
  const lnet::Program* root = lnet::GetProgram(data);
  if (!FootprintBound(size).Program(*root)) {
    return DataLossError(Cat(where, ": corrupt lnet file (objects share data: they would unpack ",
                             "to more than the ", size, " bytes the file holds)"));
  }

  Program program;
  root->UnPackTo(&program);
  RETURN_IF_ERROR(ir::ValidateProgram(program).WithContext(where));
  return program;
}

StatusOr<Program> ReadProgramFile(const std::string& path) {
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes, ReadFileBytes(path));
  return ParseProgram(bytes, path);
}

}  // namespace sddpg::formats
