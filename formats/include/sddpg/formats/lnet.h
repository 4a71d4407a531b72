// The compiled program's file (.lnet): writer and reader. The Program itself
// and its validator are ir/program.h. Reading follows one path for every byte
// source:
//
//   size sanity -> file identifier "LNET" -> schema_version peek (refuses
//   files newer than kLnetSchemaVersion) -> flatbuffers Verifier (bounded
//   depth, tables and size) -> aliasing bound (a verified buffer whose
//   offsets share data could otherwise unpack to far more memory than the
//   file holds) -> UnPack -> ValidateProgram.
//
// A Program that ParseProgram returns, or that ValidateProgram accepts, is
// safe to run without further checks: every index is in range, every CSR
// offset array is consistent, and every field is within the hardware limits
// of loihi_model/chip.h.
#ifndef SDDPG_FORMATS_LNET_H_
#define SDDPG_FORMATS_LNET_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"

namespace sddpg::formats {

using ir::Program;

// Validates, then packs with the "LNET" identifier, stamping
// schema_version = kLnetSchemaVersion.
StatusOr<std::vector<std::uint8_t>> SerializeProgram(const ir::Program& program);

// SerializeProgram, then an atomic write: on any error no file is left.
Status WriteProgramFile(const std::string& path, const ir::Program& program);

// Reads a program from untrusted bytes; `source_name` (usually the file
// path) prefixes every error message. Codes: OutOfRange (too short),
// InvalidArgument (not an lnet file), Unimplemented (newer schema version),
// DataLoss (verifier or aliasing failure, missing schema version),
// ResourceExhausted (buffer over the flatbuffers 2 GiB limit), and the codes
// of ValidateProgram.
StatusOr<ir::Program> ParseProgram(std::span<const std::uint8_t> bytes,
                                   const std::string& source_name);

// ReadFileBytes + ParseProgram.
StatusOr<ir::Program> ReadProgramFile(const std::string& path);

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_LNET_H_
