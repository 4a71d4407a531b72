#include "sddpg/base/file_util.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include <sys/stat.h>
#include <unistd.h>

namespace sddpg {

StatusOr<std::vector<std::uint8_t>> ReadFileBytes(const std::string& path,
                                                  std::uint64_t max_bytes) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    return InvalidArgumentError(path + ": is a directory, expected a file");
  }
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) {
    return NotFoundError(path + ": cannot open (" + std::strerror(errno) + ")");
  }
  std::vector<std::uint8_t> bytes;
  std::uint8_t buffer[1 << 16];
  while (true) {
    const std::size_t n = std::fread(buffer, 1, sizeof(buffer), file);
    if (n > 0) {
      if (bytes.size() + n > max_bytes) {
        std::fclose(file);
        return ResourceExhaustedError(path + ": file is larger than the limit of " +
                                      std::to_string(max_bytes) + " bytes");
      }
      bytes.insert(bytes.end(), buffer, buffer + n);
    }
    if (n < sizeof(buffer)) break;
  }
  const bool failed = std::ferror(file) != 0;
  std::fclose(file);
  if (failed) return DataLossError(path + ": read error");
  return bytes;
}

Status WriteFileAtomically(const std::string& path, std::span<const std::uint8_t> data) {
  // Renaming over a device, pipe or socket would replace it with a regular
  // file (`-o /dev/null` once replaced the machine's /dev/null); refuse.
  struct stat existing {};
  if (::stat(path.c_str(), &existing) == 0 && !S_ISREG(existing.st_mode)) {
    return InvalidArgumentError(
        path + ": exists and is not a regular file (" +
        (S_ISDIR(existing.st_mode) ? "a directory" : "a device, pipe or socket") +
        "); outputs are written by renaming a new file over the path, "
        "which would replace it");
  }
  const std::filesystem::path target(path);
  std::filesystem::path dir = target.parent_path();
  if (dir.empty()) dir = ".";
  std::string tmp_template = (dir / ("." + target.filename().string() + ".tmpXXXXXX")).string();
  std::vector<char> tmp_name(tmp_template.begin(), tmp_template.end());
  tmp_name.push_back('\0');
  const int fd = ::mkstemp(tmp_name.data());
  if (fd < 0) {
    return InvalidArgumentError(path + ": cannot create output file (" + std::strerror(errno) +
                                ")");
  }
  // mkstemp creates 0600; outputs get the permissions an ordinary open() would give.
  const mode_t mask = ::umask(0);
  ::umask(mask);
  ::fchmod(fd, 0666 & ~mask);
  std::size_t written = 0;
  while (written < data.size()) {
    const ssize_t n = ::write(fd, data.data() + written, data.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string reason = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp_name.data());
      return DataLossError(path + ": write failed (" + reason + ")");
    }
    written += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp_name.data());
    return DataLossError(path + ": cannot flush output file");
  }
  if (std::rename(tmp_name.data(), path.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    ::unlink(tmp_name.data());
    return InvalidArgumentError(path + ": cannot rename temporary file into place (" + reason +
                                ")");
  }
  return OkStatus();
}

Status WriteFileAtomically(const std::string& path, const std::string& text) {
  return WriteFileAtomically(
      path, std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(text.data()),
                                          text.size()));
}

}  // namespace sddpg
