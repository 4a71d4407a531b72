#include "arrays.h"

#include "errors.h"
#include "sddpg/formats/traces.h"

namespace sddpg::python {

BufferView::BufferView(pybind11::handle object, const char* what) : what_(what) {
  if (PyObject_GetBuffer(object.ptr(), &view_, PyBUF_RECORDS_RO) != 0) {
    PyErr_Clear();
    ThrowTypeError(std::string(what) + ": expected a numpy array (or another buffer), got " +
                   std::string(pybind11::str(pybind11::type::handle_of(object).attr("__name__"))));
  }
  const char* format = view_.format != nullptr ? view_.format : "B";
  if (*format == '@' || *format == '=' || *format == '<') ++format;
  bool ok = format[0] != '\0' && format[1] == '\0';
  switch (format[0]) {
    case '?':
      kind_ = ElementKind::kBool;
      break;
    case 'b':
    case 'h':
    case 'i':
    case 'l':
    case 'q':
    case 'n':
      kind_ = ElementKind::kSigned;
      break;
    case 'B':
    case 'H':
    case 'I':
    case 'L':
    case 'Q':
    case 'N':
      kind_ = ElementKind::kUnsigned;
      break;
    case 'f':
    case 'd':
      kind_ = ElementKind::kFloat;
      break;
    default:
      ok = false;
  }
  ok = ok && view_.itemsize >= 1 && view_.itemsize <= 8 && view_.ndim >= 0 && view_.ndim <= 3;
  if (!ok) {
    const std::string got = view_.format != nullptr ? view_.format : "?";
    const int ndim = view_.ndim;
    PyBuffer_Release(&view_);
    if (ndim > 3) {
      ThrowValueError(std::string(what) + ": an array of " + std::to_string(ndim) +
                      " dimensions is more than this argument takes");
    }
    ThrowTypeError(std::string(what) + ": element format '" + got +
                   "' is not bool, an integer, float32 or float64 in native byte order");
  }
}

BufferView::~BufferView() { PyBuffer_Release(&view_); }

std::string BufferView::ShapeString() const {
  std::string out = "(";
  for (int d = 0; d < view_.ndim; ++d) {
    if (d > 0) out += ", ";
    out += std::to_string(view_.shape[d]);
  }
  if (view_.ndim == 1) out += ",";
  return out + ")";
}

std::string BufferView::DTypeName() const {
  const std::string bits = std::to_string(8 * view_.itemsize);
  switch (kind_) {
    case ElementKind::kBool:
      return "bool";
    case ElementKind::kSigned:
      return "int" + bits;
    case ElementKind::kUnsigned:
      return "uint" + bits;
    case ElementKind::kFloat:
      return "float" + bits;
  }
  return "?";
}

double BufferView::ReadDouble(const char* p) const {
  if (kind_ == ElementKind::kFloat) {
    if (view_.itemsize == 4) {
      float f;
      std::memcpy(&f, p, sizeof(f));
      return f;
    }
    double d;
    std::memcpy(&d, p, sizeof(d));
    return d;
  }
  return static_cast<double>(ReadInteger(p));
}

std::int64_t BufferView::ReadInteger(const char* p) const {
  switch (view_.itemsize) {
    case 1:
      return kind_ == ElementKind::kSigned
                 ? static_cast<std::int64_t>(*reinterpret_cast<const std::int8_t*>(p))
                 : static_cast<std::int64_t>(*reinterpret_cast<const std::uint8_t*>(p));
    case 2: {
      std::uint16_t u;
      std::memcpy(&u, p, 2);
      return kind_ == ElementKind::kSigned ? static_cast<std::int16_t>(u) : u;
    }
    case 4: {
      std::uint32_t u;
      std::memcpy(&u, p, 4);
      return kind_ == ElementKind::kSigned ? static_cast<std::int32_t>(u) : u;
    }
    default: {
      std::uint64_t u;
      std::memcpy(&u, p, 8);
      // uint64 values above int64's range are clamped: every caller rejects
      // them as out of range anyway.
      if (kind_ != ElementKind::kSigned && u > static_cast<std::uint64_t>(INT64_MAX)) {
        return INT64_MAX;
      }
      return static_cast<std::int64_t>(u);
    }
  }
}

void BufferView::RequireKind(bool allow_integers, bool allow_floats, const char* expected) const {
  const bool integer = kind_ != ElementKind::kFloat;
  if ((integer && allow_integers) || (!integer && allow_floats)) return;
  ThrowTypeError(std::string(what_) + ": expected " + expected + ", got dtype " + DTypeName());
}

void BufferView::RequireShape(int ndim, const std::string& expected) const {
  if (view_.ndim == ndim) return;
  ThrowValueError(std::string(what_) + ": expected shape " + expected + ", got " + ShapeString());
}

ir::StatesTrace StatesFromArray(pybind11::handle states, int inputs) {
  const BufferView view(states, "states");
  view.RequireKind(false, true, "float32 or float64 input probabilities");
  const std::string expected = "(inferences, inputs = " + std::to_string(inputs) + ")";
  view.RequireShape(2, expected);
  if (view.shape(1) != inputs) {
    ThrowValueError("states: expected shape " + expected + ", got " + view.ShapeString());
  }
  ir::StatesTrace trace;
  trace.num_inputs = inputs;
  trace.probabilities.resize(static_cast<std::size_t>(view.shape(0)) * inputs);
  std::size_t k = 0;
  for (Py_ssize_t n = 0; n < view.shape(0); ++n) {
    for (int i = 0; i < inputs; ++i) {
      trace.probabilities[k++] = static_cast<float>(view.ReadDouble(view.At(n, i)));
    }
  }
  // The checks ReadStatesCsv applies (each value in [0, 1], finite).
  ThrowIfError(formats::ValidateStatesTrace(trace).WithContext("states"));
  return trace;
}

}  // namespace sddpg::python
