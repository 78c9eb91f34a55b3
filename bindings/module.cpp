// freewrist._core: the C++ library's Python face. One file per area.
#include "common.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "freewrist C++ core: the code that runs on the robot, bound for tests, simulation and experiments.";
  m.attr("__version__") = FREEWRIST_VERSION;
  py::register_exception<freewrist::ConfigError>(m, "ConfigError", PyExc_ValueError);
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
