#include "common.hpp"

#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace freewrist {
namespace bindings {

DoubleArray as_double_array(const py::handle& value, const char* name) {
  if (value.is_none()) throw py::type_error(std::string(name) + ": expected an array of numbers, got None");
  if (py::isinstance<py::str>(value) || py::isinstance<py::bytes>(value))
    throw py::type_error(std::string(name) + ": expected an array of numbers, got a string");
  if (py::isinstance<py::array>(value)) {
    const char kind = py::reinterpret_borrow<py::array>(value).dtype().kind();
    // forcecast would silently drop an imaginary part or parse objects: refuse them.
    if (kind == 'c' || kind == 'O' || kind == 'U' || kind == 'S' || kind == 'V')
      throw py::type_error(std::string(name) + ": expected an array of real numbers, got dtype kind '" + kind + "'");
  }
  py::array_t<double, py::array::c_style | py::array::forcecast> array;
  try {
    array = DoubleArray::ensure(value);
  } catch (const py::error_already_set&) {
    array = DoubleArray();
  }
  if (!array) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + ": expected an array of numbers");
  }
  return array;
}

namespace {
// Touched only with the GIL held: the GIL is its lock.
std::unordered_map<const void*, const char*>& claims() {
  static std::unordered_map<const void*, const char*> map;
  return map;
}
}  // namespace

InUseClaim::InUseClaim(const void* object, const char* what, const char* by) : object_(object) {
  if (!object_) return;
  check_not_in_use(object_, what);
  claims().emplace(object_, by);
}

InUseClaim::~InUseClaim() {
  if (object_) claims().erase(object_);
}

void check_not_in_use(const void* object, const char* what) {
  const auto it = claims().find(object);
  if (it != claims().end())
    throw std::runtime_error(std::string(what) + ": in use by " + it->second +
                             " on another thread; a bound object is used by one call at a time (pass a clone())");
}

std::string shape_string(const DoubleArray& array) {
  std::ostringstream os;
  os << '(';
  for (py::ssize_t i = 0; i < array.ndim(); ++i) os << (i ? ", " : "") << array.shape(i);
  if (array.ndim() == 1) os << ',';
  os << ')';
  return os.str();
}

namespace {

template <int N>
Eigen::Matrix<double, N, 1> as_fixed_vector(const py::handle& value, const char* name) {
  if (const double* data = exact_vector_data(value, N)) return Eigen::Map<const Eigen::Matrix<double, N, 1>>(data);
  const DoubleArray array = as_double_array(value, name);
  if (array.ndim() != 1 || array.shape(0) != N) {
    std::ostringstream os;
    os << name << ": expected shape (" << N << ",), got " << shape_string(array);
    throw py::value_error(os.str());
  }
  Eigen::Matrix<double, N, 1> out;
  for (int i = 0; i < N; ++i) out(i) = array.at(i);
  return out;
}

}  // namespace

Eigen::Vector3d as_vector3(const py::handle& value, const char* name) { return as_fixed_vector<3>(value, name); }
Vector6d as_vector6(const py::handle& value, const char* name) { return as_fixed_vector<6>(value, name); }

Eigen::Matrix3d as_matrix3(const py::handle& value, const char* name) {
  const DoubleArray array = as_double_array(value, name);
  if (array.ndim() != 2 || array.shape(0) != 3 || array.shape(1) != 3)
    throw py::value_error(std::string(name) + ": expected shape (3, 3), got " + shape_string(array));
  Eigen::Matrix3d out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out(i, j) = array.at(i, j);
  return out;
}

Eigen::MatrixXd as_rows(const py::handle& value, const char* name, Eigen::Index cols) {
  const DoubleArray array = as_double_array(value, name);
  if (array.ndim() != 2 || array.shape(1) != cols)
    throw py::value_error(std::string(name) + ": expected shape (N, " + std::to_string(cols) + "), got " +
                          shape_string(array));
  const Eigen::Index rows = array.shape(0);
  Eigen::MatrixXd out(rows, cols);
  const double* data = array.data();
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index j = 0; j < cols; ++j) out(i, j) = data[i * cols + j];
  return out;
}

MatrixX3dRowMajor as_rows3(const py::handle& value, const char* name, bool allow_single) {
  const DoubleArray array = as_double_array(value, name);
  if (allow_single && array.ndim() == 1 && array.shape(0) == 3) {
    MatrixX3dRowMajor out(1, 3);
    for (int j = 0; j < 3; ++j) out(0, j) = array.at(j);
    return out;
  }
  if (array.ndim() != 2 || array.shape(1) != 3)
    throw py::value_error(std::string(name) + ": expected shape (N, 3)" + (allow_single ? " or (3,)" : "") +
                          ", got " + shape_string(array));
  MatrixX3dRowMajor out(array.shape(0), 3);
  std::copy(array.data(), array.data() + array.size(), out.data());
  return out;
}

}  // namespace bindings
}  // namespace freewrist
