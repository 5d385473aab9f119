// viip's compiled extensions: numpy arrays bound once and read or written in place.
//
// Every array is owned by Python (numpy, C order); a bound buffer keeps a reference to it
// (so it stays alive and at the same address) and its data pointer. Shared by the tick core
// (viip.core._core) and the closed-loop harness (viip.sim._harness).
#pragma once

#include <pybind11/pybind11.h>
#include <pybind11/numpy.h>

#include <stdexcept>
#include <string>

namespace viip {

namespace py = pybind11;

// A bound numpy array: the reference keeps it alive, the pointer is written in place.
struct Buf {
  py::object ref;
  double* p = nullptr;
  py::ssize_t size = 0;
};

inline Buf bind(py::handle obj, const char* name, py::ssize_t size) {
  if (!py::isinstance<py::array>(obj))
    throw std::invalid_argument(std::string(name) + ": must be a numpy array");
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<double>()) || !(a.flags() & py::array::c_style) || !a.writeable())
    throw std::invalid_argument(std::string(name) + ": must be a writable C-contiguous float64 array");
  if (a.size() != size)
    throw std::invalid_argument(std::string(name) + ": got " + std::to_string(a.size()) +
                                " entries; must have " + std::to_string(size));
  Buf b;
  b.ref = a;
  b.p = static_cast<double*>(a.mutable_data());
  b.size = size;
  return b;
}

// The same for a bool array (the contact flags).
inline bool* bind_bool(py::handle obj, const char* name, py::ssize_t size, py::object& keep) {
  if (!py::isinstance<py::array>(obj)) throw std::invalid_argument(std::string(name) + ": must be a numpy array");
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<bool>()) || !(a.flags() & py::array::c_style) || !a.writeable() || a.size() != size)
    throw std::invalid_argument(std::string(name) + ": must be a writable C-contiguous bool array of " +
                                std::to_string(size));
  keep = a;
  return static_cast<bool*>(a.mutable_data());
}

// A bound int64 array (indices, the support sole).
struct IBuf {
  py::object ref;
  long* p = nullptr;
  py::ssize_t size = 0;
};

inline IBuf bind_int(py::handle obj, const char* name, py::ssize_t size) {
  if (!py::isinstance<py::array>(obj)) throw std::invalid_argument(std::string(name) + ": must be a numpy array");
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<long>()) || !(a.flags() & py::array::c_style) || !a.writeable())
    throw std::invalid_argument(std::string(name) + ": must be a writable C-contiguous int64 array");
  if (size >= 0 && a.size() != size)
    throw std::invalid_argument(std::string(name) + ": got " + std::to_string(a.size()) + " entries; must have " +
                                std::to_string(size));
  IBuf b;
  b.ref = a;
  b.p = static_cast<long*>(a.mutable_data());
  b.size = a.size();
  return b;
}

}  // namespace viip
