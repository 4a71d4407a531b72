// Status -> Python exception, with the message the CLIs print after
// "error: ", so a script sees what `sddpgc` or `loihi-emu` would have said.
//
//   InvalidArgument, OutOfRange, DataLoss, ResourceExhausted -> ValueError
//   NotFound                                                 -> FileNotFoundError
//   PermissionDenied (e.g. a pickle that calls os.system)    -> PermissionError
//   Unimplemented                                            -> NotImplementedError
//   Internal                                                 -> RuntimeError
// The exception also carries `status_code`, the StatusCode name
// ("ResourceExhausted", ...), for callers that need the finer distinction.
#ifndef SDDPG_PYTHON_ERRORS_H_
#define SDDPG_PYTHON_ERRORS_H_

#include <string>
#include <utility>

#include <pybind11/pybind11.h>

#include "sddpg/base/status.h"

namespace sddpg::python {

// Argument errors found by the binding itself (dtype, shape, option names).
[[noreturn]] void ThrowValueError(const std::string& message);
[[noreturn]] void ThrowTypeError(const std::string& message);
[[noreturn]] void ThrowRuntimeError(const std::string& message);

// The Python exception type for `code` (a borrowed reference).
PyObject* ExceptionTypeFor(StatusCode code);

// Sets the Python error for a non-OK `status` and throws
// pybind11::error_already_set. Needs the GIL.
[[noreturn]] void ThrowStatus(const Status& status);

inline void ThrowIfError(const Status& status) {
  if (!status.ok()) ThrowStatus(status);
}

template <typename T>
T ValueOrThrow(StatusOr<T>&& result) {
  if (!result.ok()) ThrowStatus(result.status());
  return std::move(result).value();
}

// An option's value looked up by name (an energy profile, a board): an
// unknown name is the caller's ValueError, not a missing file.
template <typename T>
T OptionOrThrow(StatusOr<T>&& result) {
  if (!result.ok()) ThrowValueError(result.status().message());
  return std::move(result).value();
}

}  // namespace sddpg::python

#endif  // SDDPG_PYTHON_ERRORS_H_
