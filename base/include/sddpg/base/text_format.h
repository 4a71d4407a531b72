// The small text-formatting helpers every human-readable report shares, so
// that tables line up the same way in sddpgc, loihi-emu and nav-eval.
#ifndef SDDPG_BASE_TEXT_FORMAT_H_
#define SDDPG_BASE_TEXT_FORMAT_H_

#include <cstddef>
#include <cstdio>
#include <sstream>
#include <string>
#include <type_traits>

namespace sddpg {

// `value` with exactly `precision` digits after the point ("%.*f").
inline std::string FormatFixed(double value, int precision) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", precision, value);
  return buffer;
}

// `text` padded with spaces to `width` columns; text that does not fit keeps
// one trailing space so neighbouring columns never run together.
inline std::string PadCell(const std::string& text, std::size_t width) {
  return text.size() >= width ? text + " " : text + std::string(width - text.size(), ' ');
}

// Formats its arguments into one message. Byte-sized integers print as
// numbers, not characters: most lnet fields are uint8, and an error naming
// "axon \x03" would help no one.
template <typename... Args>
std::string Cat(const Args&... args) {
  std::ostringstream out;
  auto put = [&out](const auto& a) {
    using T = std::decay_t<decltype(a)>;
    if constexpr (std::is_integral_v<T> && sizeof(T) == 1 && !std::is_same_v<T, bool>) {
      out << static_cast<int>(a);
    } else {
      out << a;
    }
  };
  (put(args), ...);
  return out.str();
}

}  // namespace sddpg

#endif  // SDDPG_BASE_TEXT_FORMAT_H_
