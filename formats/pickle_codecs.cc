// The pickle reader's codecs: how opcode arguments become values. Decimal
// (INT, LONG) and two's-complement (LONG1, LONG4) integers, Python 2 string
// escapes (STRING), raw-unicode-escape (UNICODE), UTF-8 validation and the
// latin-1 round trip that numpy's protocol-2 pickles rely on.
#include <algorithm>
#include <optional>

#include "pickle_internal.h"

namespace sddpg::formats::pickle_internal {
namespace {

void AppendUtf8(std::uint32_t cp, std::string* out) {
  if (cp < 0x80) {
    out->push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    out->push_back(static_cast<char>(0xc0 | (cp >> 6)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  } else if (cp < 0x10000) {
    out->push_back(static_cast<char>(0xe0 | (cp >> 12)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  } else {
    out->push_back(static_cast<char>(0xf0 | (cp >> 18)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  }
}

// Decodes UTF-8 as Python's pickle does ("surrogatepass": lone surrogates
// are accepted). Calls `sink(code_point)`; returns the offset of the first
// invalid byte, or npos when the text is valid.
template <typename Sink>
std::size_t DecodeUtf8(std::string_view s, Sink&& sink) {
  std::size_t i = 0;
  while (i < s.size()) {
    const std::uint8_t c = static_cast<std::uint8_t>(s[i]);
    std::uint32_t cp;
    int extra;
    std::uint32_t min;
    if (c < 0x80) {
      sink(c);
      ++i;
      continue;
    } else if ((c & 0xe0) == 0xc0) {
      cp = c & 0x1f, extra = 1, min = 0x80;
    } else if ((c & 0xf0) == 0xe0) {
      cp = c & 0x0f, extra = 2, min = 0x800;
    } else if ((c & 0xf8) == 0xf0) {
      cp = c & 0x07, extra = 3, min = 0x10000;
    } else {
      return i;
    }
    if (s.size() - i <= static_cast<std::size_t>(extra)) return i;
    for (int k = 1; k <= extra; ++k) {
      const std::uint8_t d = static_cast<std::uint8_t>(s[i + k]);
      if ((d & 0xc0) != 0x80) return i;
      cp = (cp << 6) | (d & 0x3f);
    }
    if (cp < min || cp > 0x10ffff) return i;
    sink(cp);
    i += extra + 1;
  }
  return std::string_view::npos;
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// ---------------------------------------------------------------------------
// Integers beyond int64.

// Strips redundant sign-extension bytes; returns the int64 value when it fits.
std::optional<std::int64_t> NormalizeTwosComplement(std::vector<std::uint8_t>* le) {
  if (le->empty()) return 0;
  while (le->size() > 1) {
    const std::uint8_t last = le->back();
    const std::uint8_t prev = (*le)[le->size() - 2];
    if ((last == 0x00 && (prev & 0x80) == 0) || (last == 0xff && (prev & 0x80) != 0)) {
      le->pop_back();
    } else {
      break;
    }
  }
  if (le->size() > 8) return std::nullopt;
  std::uint64_t u = (le->back() & 0x80) ? ~std::uint64_t{0} : 0;
  for (std::size_t i = 0; i < le->size(); ++i) {
    u &= ~(std::uint64_t{0xff} << (8 * i));
    u |= std::uint64_t{(*le)[i]} << (8 * i);
  }
  return static_cast<std::int64_t>(u);
}

// Python refuses int() of more digits than this (sys.get_int_max_str_digits),
// which also keeps the quadratic decimal conversion below cheap.
constexpr std::size_t kMaxDecimalDigits = 4300;

}  // namespace

std::string Printable(std::string_view s, std::size_t max_len) {
  std::string out;
  for (std::size_t i = 0; i < s.size() && i < max_len; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      static constexpr char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (s.size() > max_len) out += "...";
  return out;
}

std::string Latin1ToUtf8(std::string_view bytes) {
  std::string out;
  out.reserve(bytes.size());
  for (char c : bytes) AppendUtf8(static_cast<std::uint8_t>(c), &out);
  return out;
}

// str.encode('latin1'): false if a character is above U+00FF.
bool Utf8ToLatin1(std::string_view text, std::vector<std::uint8_t>* out) {
  bool ok = true;
  out->clear();
  out->reserve(text.size());
  const std::size_t bad = DecodeUtf8(text, [&](std::uint32_t cp) {
    if (cp > 0xff) ok = false;
    out->push_back(static_cast<std::uint8_t>(cp));
  });
  return ok && bad == std::string_view::npos;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) {
    s.remove_prefix(1);
  }
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

// ---------------------------------------------------------------------------
// Opcode arguments.

Status Unpickler::PushInt(std::vector<std::uint8_t> le) {
  if (std::optional<std::int64_t> v = NormalizeTwosComplement(&le)) {
    return PushNew(*v);
  }
  RETURN_IF_ERROR(Charge(le.size()));
  return PushNew(PyBigInt{std::move(le)});
}

Status Unpickler::PushDecimal(std::string_view text, bool is_long) {
  text = Trim(text);
  if (is_long && !text.empty() && text.back() == 'L') text.remove_suffix(1);
  if (!is_long && (text == "01" || text == "00")) return PushNew(text == "01");
  bool negative = false;
  std::string_view digits = text;
  if (!digits.empty() && (digits[0] == '-' || digits[0] == '+')) {
    negative = digits[0] == '-';
    digits.remove_prefix(1);
  }
  if (digits.empty() ||
      !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return Corrupt(Cat("expected a decimal integer, found '", Printable(text), "'"));
  }
  if (digits.size() > kMaxDecimalDigits) {
    return ResourceExhaustedError(Cat(OpName(op_), " at byte ", op_pos_, ": integer with ",
                                      digits.size(), " digits (at most ", kMaxDecimalDigits,
                                      " are accepted)"));
  }
  // Magnitude in little-endian base 256, then two's complement.
  std::vector<std::uint8_t> mag;
  for (char c : digits) {
    unsigned carry = static_cast<unsigned>(c - '0');
    for (std::uint8_t& b : mag) {
      const unsigned v = b * 10u + carry;
      b = static_cast<std::uint8_t>(v & 0xff);
      carry = v >> 8;
    }
    while (carry != 0) {
      mag.push_back(static_cast<std::uint8_t>(carry & 0xff));
      carry >>= 8;
    }
  }
  mag.push_back(0);  // room for the sign bit
  if (negative) {
    unsigned carry = 1;
    for (std::uint8_t& b : mag) {
      const unsigned v = static_cast<std::uint8_t>(~b) + carry;
      b = static_cast<std::uint8_t>(v & 0xff);
      carry = v >> 8;
    }
  }
  return PushInt(std::move(mag));
}

Status Unpickler::PushString(std::string text) {
  RETURN_IF_ERROR(Charge(text.size()));
  return PushNew(std::move(text));
}

Status Unpickler::PushUtf8(std::span<const std::uint8_t> bytes) {
  std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  const std::size_t bad = DecodeUtf8(text, [](std::uint32_t) {});
  if (bad != std::string_view::npos) {
    return Corrupt(Cat("invalid UTF-8 at offset ", bad, " of a ", bytes.size(), "-byte string"));
  }
  return PushString(std::string(text));
}

Status Unpickler::PushBytes(std::span<const std::uint8_t> bytes) {
  RETURN_IF_ERROR(Charge(bytes.size()));
  return PushNew(PyBytes{std::vector<std::uint8_t>(bytes.begin(), bytes.end())});
}

// STRING: a Python 2 repr, decoded like codecs.escape_decode, then latin-1.
Status Unpickler::PushProtocol0String(std::string_view line) {
  if (line.size() < 2 || line.front() != line.back() ||
      (line.front() != '\'' && line.front() != '"')) {
    return Corrupt("the STRING argument must be quoted");
  }
  line = line.substr(1, line.size() - 2);
  std::string raw;
  for (std::size_t i = 0; i < line.size(); ++i) {
    if (line[i] != '\\') {
      raw += line[i];
      continue;
    }
    if (++i == line.size()) return Corrupt("STRING ends with a lone backslash");
    const char c = line[i];
    switch (c) {
      case '\n':
        break;
      case '\\':
        raw += '\\';
        break;
      case '\'':
        raw += '\'';
        break;
      case '"':
        raw += '"';
        break;
      case 'a':
        raw += '\a';
        break;
      case 'b':
        raw += '\b';
        break;
      case 'f':
        raw += '\f';
        break;
      case 'n':
        raw += '\n';
        break;
      case 'r':
        raw += '\r';
        break;
      case 't':
        raw += '\t';
        break;
      case 'v':
        raw += '\v';
        break;
      case 'x': {
        if (i + 2 >= line.size() || HexValue(line[i + 1]) < 0 || HexValue(line[i + 2]) < 0) {
          return Corrupt("invalid \\x escape in STRING");
        }
        raw += static_cast<char>(HexValue(line[i + 1]) * 16 + HexValue(line[i + 2]));
        i += 2;
        break;
      }
      default:
        if (c >= '0' && c <= '7') {
          int v = c - '0';
          for (int k = 0; k < 2 && i + 1 < line.size() && line[i + 1] >= '0' && line[i + 1] <= '7';
               ++k) {
            v = v * 8 + (line[++i] - '0');
          }
          raw += static_cast<char>(v & 0xff);
        } else {
          raw += '\\';
          raw += c;
        }
    }
  }
  return PushString(Latin1ToUtf8(raw));
}

// UNICODE: raw-unicode-escape, i.e. latin-1 with \uXXXX and \UXXXXXXXX.
Status Unpickler::PushProtocol0Unicode(std::string_view line) {
  std::string out;
  std::size_t i = 0;
  while (i < line.size()) {
    if (line[i] != '\\') {
      AppendUtf8(static_cast<std::uint8_t>(line[i]), &out);
      ++i;
      continue;
    }
    std::size_t run = 0;
    while (i + run < line.size() && line[i + run] == '\\') ++run;
    const std::size_t after = i + run;
    const bool escape =
        run % 2 == 1 && after < line.size() && (line[after] == 'u' || line[after] == 'U');
    out.append(escape ? run - 1 : run, '\\');
    i = after;
    if (!escape) continue;
    const std::size_t ndigits = line[after] == 'u' ? 4 : 8;
    if (line.size() - after - 1 < ndigits) return Corrupt("truncated \\u escape in UNICODE");
    std::uint32_t cp = 0;
    for (std::size_t k = 0; k < ndigits; ++k) {
      const int h = HexValue(line[after + 1 + k]);
      if (h < 0) return Corrupt("invalid \\u escape in UNICODE");
      cp = cp * 16 + static_cast<std::uint32_t>(h);
    }
    if (cp > 0x10ffff) return Corrupt("\\U escape beyond U+10FFFF in UNICODE");
    AppendUtf8(cp, &out);
    i = after + 1 + ndigits;
  }
  return PushString(std::move(out));
}

}  // namespace sddpg::formats::pickle_internal
