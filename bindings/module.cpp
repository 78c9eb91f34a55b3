// freewrist._core: the C++ library's Python face. One file per area.
#include "common.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "freewrist C++ core: the code that runs on the robot, bound for tests, simulation and experiments.";
  m.attr("__version__") = FREEWRIST_VERSION;
  // Never freed: a static py::object would be released after the interpreter.
  static auto* config_error = new py::exception<freewrist::ConfigError>(m, "ConfigError", PyExc_ValueError);
  // A message can quote a file's bytes (a name, a line) that are not UTF-8:
  // decode it with backslash escapes, so that the error stays a ConfigError
  // (pybind11's own translation would raise UnicodeDecodeError instead).
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const freewrist::ConfigError& e) {
      const std::string text = e.what();
      PyObject* message = PyUnicode_DecodeUTF8(text.data(), static_cast<Py_ssize_t>(text.size()), "backslashreplace");
      PyErr_SetObject(config_error->ptr(), message);
      Py_XDECREF(message);
    }
  });
  freewrist::bindings::bind_model(m);
  freewrist::bindings::bind_kinematics(m);
  freewrist::bindings::bind_hal(m);
  freewrist::bindings::bind_control(m);
  freewrist::bindings::bind_estimation(m);
  freewrist::bindings::bind_sim(m);
  freewrist::bindings::bind_tissue(m);
  freewrist::bindings::bind_rt(m);
  freewrist::bindings::bind_cia402(m);
  freewrist::bindings::bind_config(m);
  freewrist::bindings::bind_rt_runner(m);
}
