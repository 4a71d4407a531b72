#include "errors.h"

#include <string>

namespace sddpg::python {

PyObject* ExceptionTypeFor(StatusCode code) {
  switch (code) {
    case StatusCode::kNotFound:
      return PyExc_FileNotFoundError;
    case StatusCode::kPermissionDenied:
      return PyExc_PermissionError;
    case StatusCode::kUnimplemented:
      return PyExc_NotImplementedError;
    case StatusCode::kInternal:
    case StatusCode::kOk:  // never raised; a bug if it were
      return PyExc_RuntimeError;
    case StatusCode::kInvalidArgument:
    case StatusCode::kOutOfRange:
    case StatusCode::kDataLoss:
    case StatusCode::kResourceExhausted:
      return PyExc_ValueError;
  }
  return PyExc_RuntimeError;
}

void ThrowStatus(const Status& status) {
  PyObject* type = ExceptionTypeFor(status.code());
  // One argument, so str(exception) is exactly the CLI's message.
  pybind11::object exception = pybind11::reinterpret_steal<pybind11::object>(
      PyObject_CallFunction(type, "s", status.message().c_str()));
  if (!exception) throw pybind11::error_already_set();
  exception.attr("status_code") = std::string(StatusCodeName(status.code()));
  PyErr_SetObject(type, exception.ptr());
  throw pybind11::error_already_set();
}

void ThrowValueError(const std::string& message) { throw pybind11::value_error(message); }
void ThrowTypeError(const std::string& message) { throw pybind11::type_error(message); }
void ThrowRuntimeError(const std::string& message) {
  PyErr_SetString(PyExc_RuntimeError, message.c_str());
  throw pybind11::error_already_set();
}

}  // namespace sddpg::python
