// Inputs from numpy (or any object with the buffer protocol: memoryview,
// array.array) without per-element Python work: the buffer is read in
// place with its strides, and converted only where the C++ side needs
// another element type or layout. Constructing a view allocates nothing,
// which is what keeps Controller.act free of allocations.
#ifndef SDDPG_PYTHON_ARRAYS_H_
#define SDDPG_PYTHON_ARRAYS_H_

#include <cstdint>
#include <cstring>
#include <string>

#include <pybind11/pybind11.h>

#include "sddpg/ir/traces.h"

namespace sddpg::python {

enum class ElementKind { kBool, kSigned, kUnsigned, kFloat };

class BufferView {
 public:
  // TypeError when `object` has no buffer interface or an element type other
  // than bool, integers, float32 and float64 in native byte order; `what`
  // names the argument in the message.
  BufferView(pybind11::handle object, const char* what);
  ~BufferView();
  BufferView(const BufferView&) = delete;
  BufferView& operator=(const BufferView&) = delete;

  int ndim() const { return view_.ndim; }
  Py_ssize_t shape(int d) const { return view_.shape[d]; }
  ElementKind kind() const { return kind_; }
  Py_ssize_t itemsize() const { return view_.itemsize; }
  bool is_c_contiguous() const { return PyBuffer_IsContiguous(&view_, 'C') != 0; }
  const char* data() const { return static_cast<const char*>(view_.buf); }
  const char* what() const { return what_; }

  // "(3, 5, 24)", numpy's spelling.
  std::string ShapeString() const;
  // "float64", "int32", "uint8", "bool".
  std::string DTypeName() const;

  // The element at a (row-major) index of up to three dimensions.
  const char* At(Py_ssize_t i0, Py_ssize_t i1 = 0, Py_ssize_t i2 = 0) const {
    const char* p = data() + i0 * view_.strides[0];
    if (view_.ndim > 1) p += i1 * view_.strides[1];
    if (view_.ndim > 2) p += i2 * view_.strides[2];
    return p;
  }
  double ReadDouble(const char* p) const;
  // Integer and bool elements only.
  std::int64_t ReadInteger(const char* p) const;

  // TypeError unless the elements are of one of `kinds`, named by `expected`.
  void RequireKind(bool allow_integers, bool allow_floats, const char* expected) const;
  // ValueError unless ndim() == ndim, with `expected` as the wanted shape.
  void RequireShape(int ndim, const std::string& expected) const;

 private:
  Py_buffer view_{};
  ElementKind kind_ = ElementKind::kFloat;
  const char* what_;
};

// A float (inferences, inputs) array of input probabilities as a states
// trace, checked as ReadStatesCsv checks a STATES.csv (each value in [0, 1]):
// ValueError naming `states` otherwise, TypeError for a non-float dtype.
ir::StatesTrace StatesFromArray(pybind11::handle states, int inputs);

}  // namespace sddpg::python

#endif  // SDDPG_PYTHON_ARRAYS_H_
