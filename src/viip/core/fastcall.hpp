// Methods called on every control tick, bound as METH_FASTCALL method descriptors.
//
// pybind11's generic dispatcher (its function record, overload loop and argument casters)
// costs about 0.2 µs a call; a tick makes three such calls into the core, a period of the
// closed loop three more into the harness (src/viip/sim/_harness.cpp). These bind the
// same member functions under the same names, taking the same positional arguments
// (float, int, bool or any object) and giving the same results and exceptions (pybind11's
// registered translators), without the generic dispatch. Keyword arguments are not taken.
#pragma once

#include <pybind11/pybind11.h>

#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

namespace viip::fastcall {

namespace py = pybind11;

template <class T>
T arg(PyObject* o);

template <>
inline double arg<double>(PyObject* o) {
  const double x = PyFloat_AsDouble(o);
  if (x == -1.0 && PyErr_Occurred()) throw py::error_already_set();
  return x;
}

template <>
inline long arg<long>(PyObject* o) {
  if (!PyLong_Check(o)) {
    PyErr_SetString(PyExc_TypeError, "an integer is required");
    throw py::error_already_set();
  }
  const long x = PyLong_AsLong(o);
  if (x == -1 && PyErr_Occurred()) throw py::error_already_set();
  return x;
}

template <>
inline int arg<int>(PyObject* o) {
  return static_cast<int>(arg<long>(o));
}

template <>
inline bool arg<bool>(PyObject* o) {
  const int r = PyObject_IsTrue(o);
  if (r < 0) throw py::error_already_set();
  return r != 0;
}

template <>
inline py::handle arg<py::handle>(PyObject* o) {
  return py::handle(o);
}

template <>
inline py::object arg<py::object>(PyObject* o) {
  return py::reinterpret_borrow<py::object>(o);
}

inline PyObject* result(double x) { return PyFloat_FromDouble(x); }
inline PyObject* result(bool x) { return PyBool_FromLong(x ? 1 : 0); }
inline PyObject* result(int x) { return PyLong_FromLong(x); }
inline PyObject* result(py::object x) { return x.release().ptr(); }

template <class M>
struct traits;

template <class C, class R, class... A>
struct traits<R (C::*)(A...)> {
  using cls = C;
  using ret = R;
  static constexpr Py_ssize_t n = sizeof...(A);
  template <Py_ssize_t I>
  using at = std::tuple_element_t<I, std::tuple<A...>>;
};

template <class C, class R, class... A>
struct traits<R (C::*)(A...) const> : traits<R (C::*)(A...)> {};

template <auto M, class T, Py_ssize_t... I>
PyObject* invoke(typename T::cls& obj, PyObject* const* args, std::integer_sequence<Py_ssize_t, I...>) {
  if constexpr (std::is_void_v<typename T::ret>) {  // None, as pybind11 returns
    (obj.*M)(arg<std::decay_t<typename T::template at<I>>>(args[I])...);
    Py_RETURN_NONE;
  } else {
    return result((obj.*M)(arg<std::decay_t<typename T::template at<I>>>(args[I])...));
  }
}

// The METH_FASTCALL function of member M; with `trailing_false`, its last (bool) argument
// may be left out and is then false (a default of the pybind11 binding it replaces).
template <auto M, bool trailing_false = false>
PyObject* call(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
  using T = traits<decltype(M)>;
  PyObject* full[T::n > 0 ? T::n : 1];
  if (trailing_false && nargs == T::n - 1) {
    for (Py_ssize_t i = 0; i < nargs; ++i) full[i] = args[i];
    full[T::n - 1] = Py_False;
    args = full;
    nargs = T::n;
  }
  if (nargs != T::n) {
    PyErr_Format(PyExc_TypeError, "takes %zd positional arguments, got %zd", T::n, nargs);
    return nullptr;
  }
  try {
    py::detail::make_caster<typename T::cls> caster;
    if (!caster.load(self, false)) {
      PyErr_SetString(PyExc_TypeError, "not an instance of the bound class");
      return nullptr;
    }
    auto& obj = py::detail::cast_op<typename T::cls&>(caster);
    return invoke<M, T>(obj, args, std::make_integer_sequence<Py_ssize_t, T::n>{});
  } catch (...) {
    py::detail::try_translate_exceptions();
    return nullptr;
  }
}

// obj.<name> (`name` interned once by the caller); raises as Python does
inline py::object get_attr(py::handle obj, PyObject* name) {
  PyObject* r = PyObject_GetAttr(obj.ptr(), name);
  if (r == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::object>(r);
}

// float(obj.<name>), raising as Python does
inline double get_float(py::handle obj, PyObject* name) {
  const double x = PyFloat_AsDouble(get_attr(obj, name).ptr());
  if (x == -1.0 && PyErr_Occurred()) throw py::error_already_set();
  return x;
}

// obj.<name> = x
inline void set_float(py::handle obj, PyObject* name, double x) {
  PyObject* f = PyFloat_FromDouble(x);
  if (f == nullptr) throw py::error_already_set();
  const int r = PyObject_SetAttr(obj.ptr(), name, f);
  Py_DECREF(f);
  if (r < 0) throw py::error_already_set();
}

// A METH_FASTCALL function as the PyCFunction a PyMethodDef holds (CPython calls it with
// its own signature, as METH_FASTCALL tells it; the cast goes through void (*)() so that
// compilers do not warn of an incompatible function cast).
template <class F>
inline PyCFunction method(F f) {
  return reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)()>(f));
}

// Put the method descriptor `def` on the bound class `cls` (replacing a binding of the same
// name). `def` must outlive the module (a static).
inline void bind(py::handle cls, PyMethodDef* def) {
  PyObject* d = PyDescr_NewMethod(reinterpret_cast<PyTypeObject*>(cls.ptr()), def);
  if (d == nullptr) throw py::error_already_set();
  py::setattr(cls, def->ml_name, py::reinterpret_steal<py::object>(d));
}

}  // namespace viip::fastcall
