// File access shared by every reader and writer: bounded reads, and writes
// that never leave a half-written file behind.
#ifndef SDDPG_BASE_FILE_UTIL_H_
#define SDDPG_BASE_FILE_UTIL_H_

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sddpg/base/status.h"

namespace sddpg {

// Untrusted inputs larger than this are refused before they are read.
inline constexpr std::uint64_t kMaxInputFileBytes = std::uint64_t{2} << 30;  // 2 GiB

// Reads a whole file. NotFound if it cannot be opened, ResourceExhausted if it
// is larger than `max_bytes`.
StatusOr<std::vector<std::uint8_t>> ReadFileBytes(const std::string& path,
                                                  std::uint64_t max_bytes = kMaxInputFileBytes);

// Writes `data` to a temporary file next to `path`, then renames it over
// `path`, so a failure at any point leaves no partial output. A `path` that
// exists and is not a regular file (a directory, /dev/null, a FIFO) is
// InvalidArgument and left alone.
Status WriteFileAtomically(const std::string& path, std::span<const std::uint8_t> data);
Status WriteFileAtomically(const std::string& path, const std::string& text);

}  // namespace sddpg

#endif  // SDDPG_BASE_FILE_UTIL_H_
