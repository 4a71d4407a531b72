// The small text-formatting helpers every human-readable report shares, so
// that tables line up the same way in sddpgc, loihi-emu and nav-eval.
#ifndef SDDPG_BASE_TEXT_FORMAT_H_
#define SDDPG_BASE_TEXT_FORMAT_H_

#include <cstddef>
#include <cstdio>
#include <string>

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

}  // namespace sddpg

#endif  // SDDPG_BASE_TEXT_FORMAT_H_
