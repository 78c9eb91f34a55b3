// Conversions shared by the binding files: numpy in, shapes checked (a wrong
// shape is a ValueError naming the argument), numpy out.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>

#include "freewrist/linalg.hpp"
#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace bindings {

namespace py = pybind11;

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// The data of value when it already is a C-contiguous float64 ndarray of
/// shape (n,) (the common case: no conversion, no copy), else nullptr. The
/// fast path of the per-call conversions; anything else takes the checked
/// path below, with its messages.
inline const double* exact_vector_data(const py::handle& value, py::ssize_t n) {
  if (!py::isinstance<py::array_t<double, py::array::c_style>>(value)) return nullptr;
  const auto* proxy = py::detail::array_proxy(value.ptr());
  if (proxy->nd != 1 || proxy->dimensions[0] != n) return nullptr;
  return reinterpret_cast<const double*>(proxy->data);
}

/// A new float64 array of the given shape (C order) and its data, to fill:
/// cheaper than returning an Eigen object (no heap copy, no capsule) or
/// building a py::array (no shape vectors): one numpy call.
inline py::array_t<double> new_array(std::initializer_list<py::ssize_t> shape, double*& data) {
  const auto& api = py::detail::npy_api::get();
  Py_intptr_t dims[4] = {0, 0, 0, 0};
  int nd = 0;
  for (const py::ssize_t n : shape) dims[nd++] = static_cast<Py_intptr_t>(n);
  // PyArray_NewFromDescr steals the descriptor's reference.
  PyObject* array = api.PyArray_NewFromDescr_(api.PyArray_Type_, api.PyArray_DescrFromType_(py::detail::npy_api::NPY_DOUBLE_),
                                              nd, dims, nullptr, nullptr, 0, nullptr);
  if (!array) throw py::error_already_set();
  data = reinterpret_cast<double*>(py::detail::array_proxy(array)->data);
  return py::reinterpret_steal<py::array_t<double>>(array);
}

template <int Rows, int Cols, int Options, int MaxRows, int MaxCols>
py::array_t<double> to_array(const Eigen::Matrix<double, Rows, Cols, Options, MaxRows, MaxCols>& m) {
  static_assert(Rows > 0 && Cols > 0, "fixed-size only");
  double* data = nullptr;
  py::array_t<double> out = Cols == 1 ? new_array({Rows}, data) : new_array({Rows, Cols}, data);
  for (int i = 0; i < Rows; ++i)
    for (int j = 0; j < Cols; ++j) data[i * Cols + j] = m(i, j);
  return out;
}

/// Any array-like of floats as a C-contiguous double array; TypeError otherwise.
DoubleArray as_double_array(const py::handle& value, const char* name);
/// Shape of a converted array as "(a, b)".
std::string shape_string(const DoubleArray& array);

Eigen::Vector3d as_vector3(const py::handle& value, const char* name);
Vector6d as_vector6(const py::handle& value, const char* name);
Eigen::Matrix3d as_matrix3(const py::handle& value, const char* name);
/// (N, 3) array; a single (3,) vector is accepted as (1, 3) when allow_single.
MatrixX3dRowMajor as_rows3(const py::handle& value, const char* name, bool allow_single = false);
/// (N, cols) array.
Eigen::MatrixXd as_rows(const py::handle& value, const char* name, Eigen::Index cols);

/// value as a T, or a TypeError naming the argument and the type expected
/// (pybind11's own cast error is a RuntimeError naming neither).
template <class T>
T cast_argument(const py::handle& value, const char* name, const char* expected) {
  try {
    return value.cast<T>();
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(name) + ": expected " + expected + ", got " +
                         py::str(py::type::of(value).attr("__name__")).cast<std::string>());
  }
}

/// Bound objects that a call running with the GIL released is using (only
/// run_rt_session releases it: the loop runs for seconds on its own thread).
/// While claimed, the object's bound methods refuse with a RuntimeError
/// instead of racing with the loop; claims and checks run with the GIL held.
class InUseClaim {
 public:
  /// RuntimeError if `object` is already claimed by another call.
  InUseClaim(const void* object, const char* what, const char* by);
  ~InUseClaim();
  InUseClaim(const InUseClaim&) = delete;
  InUseClaim& operator=(const InUseClaim&) = delete;

 private:
  const void* object_;
};
/// RuntimeError naming the call that holds `object` (a no-op when nothing does).
void check_not_in_use(const void* object, const char* what);

/// A Vector3d member of a bound class as a numpy property, its setter shape-checked.
template <class T>
void vector3_property(py::class_<T>& cls, const char* name, Eigen::Vector3d T::*member, const char* doc) {
  cls.def_property(
      name, [member](const T& self) { return Eigen::Vector3d(self.*member); },
      [member, name](T& self, const py::object& value) { self.*member = as_vector3(value, name); }, doc);
}

/// Registration of each area, called from module.cpp.
void bind_model(py::module_& m);
void bind_kinematics(py::module_& m);
void bind_hal(py::module_& m);
void bind_control(py::module_& m);
void bind_sim(py::module_& m);
void bind_rt(py::module_& m);
void bind_estimation(py::module_& m);
void bind_tissue(py::module_& m);
void bind_cia402(py::module_& m);
void bind_config(py::module_& m);
void bind_rt_runner(py::module_& m);

}  // namespace bindings
}  // namespace freewrist
