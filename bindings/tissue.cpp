// The orifice simulator (tissue models, docs/tissue.md): configuration structs,
// the built-in elements, a trampoline so that an element can be written in
// Python, and TissueEnvironment with batch calls. Scenario files are read by
// the Python package (freewrist.scenarios), which builds these objects.
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>

#include "common.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace bindings {
namespace {

// ------------------------------------------------------------------ the trampoline

/// A TissueElement whose methods are a Python subclass's. Python must
/// implement terms(W, axis, length) -> (energy, grad_axis (3,), hess_axis
/// (3, 3), grad_wrist (3,)[, normal_force]); advance(t), commit(W, axis,
/// length) and reset() are optional. Nothing raised in Python crosses the
/// noexcept boundary: add_terms() returns false (the environment reports
/// NOT_CONVERGED and names the element) and the message is kept in `error`.
class PyTissueElement : public TissueElement {
 public:
  using TissueElement::TissueElement;

  bool add_terms(const ProbePose& pose, ProbeTerms& terms) noexcept override {
    py::gil_scoped_acquire gil;
    try {
      const py::function f = py::get_override(static_cast<const TissueElement*>(this), "terms");
      if (!f) {
        set_error("terms(W, axis, length) is not implemented");
        return false;
      }
      const py::object result = f(pose.O_W, pose.O_axis, pose.length_m);
      const py::tuple items = py::tuple(result);
      if (items.size() != 4 && items.size() != 5)
        throw py::value_error("terms(): expected (energy, grad_axis, hess_axis, grad_wrist[, normal_force]), got " +
                              std::to_string(items.size()) + " items");
      const double energy = items[0].cast<double>();
      const Eigen::Vector3d grad_axis = as_vector3(items[1], "terms().grad_axis");
      const Eigen::Matrix3d hess_axis = as_matrix3(items[2], "terms().hess_axis");
      const Eigen::Vector3d grad_wrist = as_vector3(items[3], "terms().grad_wrist");
      const double normal = items.size() == 5 ? items[4].cast<double>() : 0.0;
      if (!std::isfinite(energy) || !grad_axis.allFinite() || !hess_axis.allFinite() || !grad_wrist.allFinite() ||
          !std::isfinite(normal))
        throw py::value_error("terms(): returned a non-finite value");
      terms.energy_j += energy;
      terms.grad_axis += grad_axis;
      terms.hess_axis += 0.5 * (hess_axis + hess_axis.transpose());
      terms.grad_wrist += grad_wrist;
      terms.normal_force_n += normal;
      return true;
    } catch (py::error_already_set& e) {
      set_error(e.what());
    } catch (const std::exception& e) {
      set_error(e.what());
    } catch (...) {
      set_error("unknown C++ exception");
    }
    return false;
  }

  void advance(double t_s) noexcept override { call_optional("advance", [&](const py::function& f) { f(t_s); }); }
  void commit(const ProbePose& pose) noexcept override {
    call_optional("commit", [&](const py::function& f) { f(pose.O_W, pose.O_axis, pose.length_m); });
  }
  void reset() noexcept override { call_optional("reset", [](const py::function& f) { f(); }); }
  const char* name() const noexcept override { return "python element"; }

  const std::string& error() const { return error_; }
  std::size_t failures() const { return failures_; }

 private:
  template <typename Call>
  void call_optional(const char* method, Call&& call) noexcept {
    py::gil_scoped_acquire gil;
    try {
      const py::function f = py::get_override(static_cast<const TissueElement*>(this), method);
      if (f) call(f);
    } catch (py::error_already_set& e) {
      set_error(std::string(method) + "(): " + e.what());
    } catch (const std::exception& e) {
      set_error(std::string(method) + "(): " + e.what());
    } catch (...) {
      set_error(std::string(method) + "(): unknown C++ exception");
    }
  }
  void set_error(const char* message) noexcept {
    ++failures_;
    try {
      error_ = message;
    } catch (...) {
    }
  }
  void set_error(const std::string& message) noexcept { set_error(message.c_str()); }

  std::string error_;
  std::size_t failures_ = 0;
};

// ------------------------------------------------------------------ helpers

py::tuple terms_tuple(const ProbeTerms& t) {
  return py::make_tuple(t.energy_j, t.grad_axis, t.hess_axis, t.grad_wrist, t.normal_force_n);
}

/// The element as the environment will hold it: the shared_ptr keeps the
/// Python object (and so a Python subclass's state) alive for as long as
/// C++ holds the element, even if Python drops every reference.
std::shared_ptr<TissueElement> hold_element(const py::object& element) {
  if (element.is_none()) throw ConfigError("TissueEnvironment.add_element: the element must not be null");
  auto cpp = cast_argument<std::shared_ptr<TissueElement>>(element, "element", "a TissueElement");
  auto* keep = new py::object(element);
  TissueElement* raw = cpp.get();
  return std::shared_ptr<TissueElement>(raw, [keep, cpp](TissueElement*) mutable {
    if (Py_IsInitialized()) {
      py::gil_scoped_acquire gil;
      cpp.reset();
      delete keep;
    }
  });
}

const char* kElementDoc = R"doc(
A tissue element: a term of the energy E(u; W, t) whose minimum over the unit
probe axis u gives the probe's quasi-static orientation (docs/tissue.md).

Subclass it in Python (call TissueElement.__init__(self) first) and implement

    terms(W, axis, length) -> (energy, grad_axis, hess_axis, grad_wrist[, normal_force])

with the derivatives of the energy (J) with respect to the axis u taken as a
free 3-vector (the solver projects them on the sphere), the symmetric Hessian
d2E/du2, and dE/dW at fixed u (N). Optional: advance(t), commit(W, axis,
length) (the equilibrium settled on at the last advance time), reset().
Exceptions raised there never cross into C++: the environment reports
NOT_CONVERGED and the message is in `error`. This path is slow (a few
microseconds per call): for experiments, not for the 1 kHz loop.)doc";

}  // namespace

void bind_tissue(py::module_& m) {
  // ---------------------------------------------------------------- configuration structs
  py::class_<SpringLawConfig> law(m, "SpringLawConfig", R"doc(
The force law of a tissue spring, on the deflection delta = contact - rest point:
E = 1/2 q + q^2/(4 c) + barrier, q = delta' K delta, c = lambda_max(K) * stiffening_length^2
(the stiffness doubles along the stiffest direction at a deflection of stiffening_length;
0: linear). Barrier: 1/2 k_b (rho - r_b)^2 beyond rho > r_b, rho = |(I - n n') delta|
(n = barrier_axis; zero: rho = |delta|).)doc");
  law.def(py::init([](const py::object& stiffness, double stiffening_length, double barrier_radius,
                      double barrier_stiffness, const py::object& barrier_axis) {
            SpringLawConfig c;
            c.stiffness_n_m = as_matrix3(stiffness, "stiffness_n_m");
            c.stiffening_length_m = stiffening_length;
            c.barrier_radius_m = barrier_radius;
            c.barrier_stiffness_n_m = barrier_stiffness;
            c.barrier_axis = as_vector3(barrier_axis, "barrier_axis");
            c.validate("SpringLawConfig");
            return c;
          }),
          py::arg("stiffness_n_m"), py::arg("stiffening_length_m") = 0.0, py::arg("barrier_radius_m") = 0.0,
          py::arg("barrier_stiffness_n_m") = 0.0, py::arg("barrier_axis") = Eigen::Vector3d::Zero().eval())
      .def_property(
          "stiffness_n_m", [](const SpringLawConfig& c) { return Eigen::Matrix3d(c.stiffness_n_m); },
          [](SpringLawConfig& c, const py::object& v) { c.stiffness_n_m = as_matrix3(v, "stiffness_n_m"); },
          "K, 3x3 symmetric PSD, N/m, base frame.")
      .def_readwrite("stiffening_length_m", &SpringLawConfig::stiffening_length_m)
      .def_readwrite("barrier_radius_m", &SpringLawConfig::barrier_radius_m)
      .def_readwrite("barrier_stiffness_n_m", &SpringLawConfig::barrier_stiffness_n_m);
  vector3_property(law, "barrier_axis", &SpringLawConfig::barrier_axis, "Deflection along it is not limited.");

  py::class_<CreepConfig> creep(m, "CreepConfig", R"doc(
Creep of a rest point (standard linear solid): it relaxes towards
A0 + fraction (P - A0), P the current contact point, with time_constant (s);
|A - A0| <= max_drift. time_constant = 0: no creep.)doc");
  creep
      .def(py::init([](double time_constant, double fraction, double max_drift) {
             CreepConfig c;
             c.time_constant_s = time_constant;
             c.fraction = fraction;
             c.max_drift_m = max_drift;
             c.validate("CreepConfig");
             return c;
           }),
           py::arg("time_constant_s") = 0.0, py::arg("fraction") = 0.0,
           py::arg("max_drift_m") = std::numeric_limits<double>::infinity())
      .def_readwrite("time_constant_s", &CreepConfig::time_constant_s)
      .def_readwrite("fraction", &CreepConfig::fraction)
      .def_readwrite("max_drift_m", &CreepConfig::max_drift_m)
      .def_property_readonly("enabled", &CreepConfig::enabled);

  py::class_<AnchorMotionConfig> motion(m, "AnchorMotion",
                                        "Slow physiological motion of a rest point: amplitude sin(2 pi f t + phase).");
  motion
      .def(py::init([](const py::object& amplitude, double frequency, double phase) {
             AnchorMotionConfig c;
             c.amplitude_m = as_vector3(amplitude, "amplitude_m");
             c.frequency_hz = frequency;
             c.phase_rad = phase;
             c.validate("AnchorMotion");
             return c;
           }),
           py::arg("amplitude_m") = Eigen::Vector3d::Zero().eval(), py::arg("frequency_hz") = 0.0,
           py::arg("phase_rad") = 0.0)
      .def_readwrite("frequency_hz", &AnchorMotionConfig::frequency_hz)
      .def_readwrite("phase_rad", &AnchorMotionConfig::phase_rad)
      .def("offset", &motion_offset, py::arg("t"), "The offset at time t (base frame, m).");
  vector3_property(motion, "amplitude_m", &AnchorMotionConfig::amplitude_m, "m, base frame.");

  py::class_<AnchorConfig> anchor(m, "AnchorConfig", "A rest point with its creep and physiological motion.");
  anchor
      .def(py::init([](const py::object& rest_point, const CreepConfig& c, const AnchorMotionConfig& mo) {
             AnchorConfig a;
             a.rest_point_m = as_vector3(rest_point, "rest_point_m");
             a.creep = c;
             a.motion = mo;
             a.validate("AnchorConfig");
             return a;
           }),
           py::arg("rest_point_m"), py::arg("creep") = CreepConfig(), py::arg("motion") = AnchorMotionConfig())
      .def_readwrite("creep", &AnchorConfig::creep)
      .def_readwrite("motion", &AnchorConfig::motion);
  vector3_property(anchor, "rest_point_m", &AnchorConfig::rest_point_m, "m, base frame.");

  py::class_<RingConfig>(m, "RingConfig", "An elastic orifice / canal-wall ring acting on the closest shaft point.")
      .def(py::init([](const std::string& name, const AnchorConfig& a, const SpringLawConfig& l, double end_fade) {
             RingConfig c;
             c.name = name;
             c.anchor = a;
             c.law = l;
             c.end_fade_m = end_fade;
             return c;
           }),
           py::arg("name"), py::arg("anchor"), py::arg("law"), py::arg("end_fade_m") = 0.005,
           "end_fade_m: the contact fades out within this distance of W or of the tip (m, > 0).")
      .def_readwrite("name", &RingConfig::name)
      .def_readwrite("end_fade_m", &RingConfig::end_fade_m)
      .def_readwrite("anchor", &RingConfig::anchor)
      .def_readwrite("law", &RingConfig::law);

  py::class_<PointContactConfig>(m, "PointContactConfig",
                                 "A spring from a fixed probe point (the tip by default) to a rest point.")
      .def(py::init([](const std::string& name, const AnchorConfig& a, const SpringLawConfig& l,
                       const py::object& arc_length) {
             PointContactConfig c;
             c.name = name;
             c.anchor = a;
             c.law = l;
             c.at_tip = arc_length.is_none();
             if (!c.at_tip) c.arc_length_m = cast_argument<double>(arc_length, "arc_length_m", "a number or None");
             return c;
           }),
           py::arg("name"), py::arg("anchor"), py::arg("law"), py::arg("arc_length_m") = py::none(),
           "arc_length_m: None = at the tip (s = L).")
      .def_readwrite("name", &PointContactConfig::name)
      .def_readwrite("anchor", &PointContactConfig::anchor)
      .def_readwrite("law", &PointContactConfig::law)
      .def_readwrite("at_tip", &PointContactConfig::at_tip)
      .def_readwrite("arc_length_m", &PointContactConfig::arc_length_m);

  py::class_<ProbeWeightConfig> weight(m, "ProbeWeightConfig", R"doc(
The moment of the probe's weight about W: E = -m g . (s_c u). Its constant
force at W is not counted (the arm's dynamics carry ApolloModel.passive_mass_kg
at W). ProbeWeightConfig.of(model) takes the robot model's probe.)doc");
  weight
      .def(py::init([](double mass, double com_distance, const py::object& gravity, const std::string& name) {
             ProbeWeightConfig c;
             c.mass_kg = mass;
             c.com_distance_m = com_distance;
             c.gravity_m_s2 = as_vector3(gravity, "gravity_m_s2");
             c.name = name;
             c.validate("ProbeWeightConfig");
             return c;
           }),
           py::arg("mass_kg"), py::arg("com_distance_m"), py::arg("gravity_m_s2") = Eigen::Vector3d(0.0, 0.0, -9.81),
           py::arg("name") = "probe_weight")
      .def_static("of", &ProbeWeightConfig::of, py::arg("model"),
                  "The weight of model.probe (its mass, its centre of mass along the probe) under model.gravity.")
      .def_readwrite("mass_kg", &ProbeWeightConfig::mass_kg)
      .def_readwrite("com_distance_m", &ProbeWeightConfig::com_distance_m)
      .def_readwrite("name", &ProbeWeightConfig::name);
  vector3_property(weight, "gravity_m_s2", &ProbeWeightConfig::gravity_m_s2, "m/s^2, base frame.");

  py::class_<ShaftFrictionConfig>(m, "ShaftFrictionConfig", R"doc(
Coulomb friction along the shaft (elasto-plastic: a stick spring saturating at
F_c = coulomb + normal_coefficient * sum of contact normal forces).)doc")
      .def(py::init([](double coulomb, double normal_coefficient, double stick_stiffness) {
             ShaftFrictionConfig c;
             c.coulomb_n = coulomb;
             c.normal_coefficient = normal_coefficient;
             c.stick_stiffness_n_m = stick_stiffness;
             c.validate("ShaftFrictionConfig");
             return c;
           }),
           py::arg("coulomb_n") = 0.0, py::arg("normal_coefficient") = 0.0, py::arg("stick_stiffness_n_m") = 1e4)
      .def_readwrite("coulomb_n", &ShaftFrictionConfig::coulomb_n)
      .def_readwrite("normal_coefficient", &ShaftFrictionConfig::normal_coefficient)
      .def_readwrite("stick_stiffness_n_m", &ShaftFrictionConfig::stick_stiffness_n_m)
      .def_property_readonly("enabled", &ShaftFrictionConfig::enabled);

  py::class_<TrocarConfig> trocar(m, "TrocarConfig", "A rigid trocar: a hard fulcrum (the exact lever arm).");
  trocar
      .def(py::init([](const py::object& fulcrum, const AnchorMotionConfig& mo, const std::string& name) {
             TrocarConfig c;
             c.fulcrum_m = as_vector3(fulcrum, "fulcrum_m");
             c.motion = mo;
             c.name = name;
             c.validate("TrocarConfig");
             return c;
           }),
           py::arg("fulcrum_m"), py::arg("motion") = AnchorMotionConfig(), py::arg("name") = "trocar")
      .def_readwrite("motion", &TrocarConfig::motion)
      .def_readwrite("name", &TrocarConfig::name);
  vector3_property(trocar, "fulcrum_m", &TrocarConfig::fulcrum_m, "m, base frame.");

  py::class_<TissueSolverConfig>(m, "TissueSolverConfig",
                                 "Newton on the sphere: tolerance on the moment about W (N m), iterations, step.")
      .def(py::init([](double tolerance, int max_iterations, double max_step) {
             TissueSolverConfig c;
             c.tolerance_nm = tolerance;
             c.max_iterations = max_iterations;
             c.max_step_rad = max_step;
             c.validate("TissueSolverConfig");
             return c;
           }),
           py::arg("tolerance_nm") = 1e-10, py::arg("max_iterations") = 50, py::arg("max_step_rad") = 0.3)
      .def_readwrite("tolerance_nm", &TissueSolverConfig::tolerance_nm)
      .def_readwrite("max_iterations", &TissueSolverConfig::max_iterations)
      .def_readwrite("max_step_rad", &TissueSolverConfig::max_step_rad);

  py::class_<TissueEnvironmentConfig>(m, "TissueEnvironmentConfig")
      .def(py::init([](double probe_length, const TissueSolverConfig& solver, const ShaftFrictionConfig& friction) {
             TissueEnvironmentConfig c;
             c.probe_length_m = probe_length;
             c.solver = solver;
             c.friction = friction;
             c.validate();
             return c;
           }),
           py::arg("probe_length_m") = 0.25, py::arg("solver") = TissueSolverConfig(),
           py::arg("friction") = ShaftFrictionConfig())
      .def_readwrite("probe_length_m", &TissueEnvironmentConfig::probe_length_m)
      .def_readwrite("solver", &TissueEnvironmentConfig::solver)
      .def_readwrite("friction", &TissueEnvironmentConfig::friction);

  // ---------------------------------------------------------------- elements
  py::class_<TissueElement, PyTissueElement, std::shared_ptr<TissueElement>>(m, "TissueElement", kElementDoc)
      .def(py::init<>())
      .def(
          "terms",
          [](TissueElement& e, const py::object& W, const py::object& axis, double length) {
            ProbePose pose;
            pose.O_W = as_vector3(W, "W");
            pose.O_axis = as_vector3(axis, "axis");
            pose.length_m = length;
            ProbeTerms t;
            if (!e.add_terms(pose, t)) throw py::value_error(std::string(e.name()) + ": add_terms failed");
            return terms_tuple(t);
          },
          py::arg("W"), py::arg("axis"), py::arg("length"),
          "(energy, grad_axis, hess_axis, grad_wrist, normal_force) at a pose.")
      .def("advance", &TissueElement::advance, py::arg("t"))
      .def(
          "commit",
          [](TissueElement& e, const py::object& W, const py::object& axis, double length) {
            ProbePose pose;
            pose.O_W = as_vector3(W, "W");
            pose.O_axis = as_vector3(axis, "axis");
            pose.length_m = length;
            e.commit(pose);
          },
          py::arg("W"), py::arg("axis"), py::arg("length"))
      .def("reset", &TissueElement::reset)
      .def_property_readonly("name", [](const TissueElement& e) { return std::string(e.name()); })
      .def_property_readonly(
          "error",
          [](const TissueElement& e) {
            const auto* p = dynamic_cast<const PyTissueElement*>(&e);
            return p ? p->error() : std::string();
          },
          "The last exception raised by a Python element's method ('' if none).")
      .def_property_readonly("failures", [](const TissueElement& e) {
        const auto* p = dynamic_cast<const PyTissueElement*>(&e);
        return p ? p->failures() : std::size_t{0};
      });

  const auto anchor_props = [](auto& cls) {
    using Element = typename std::remove_reference_t<decltype(cls)>::type;
    cls.def_property_readonly(
           "rest_point", [](const Element& e) { return Eigen::Vector3d(e.anchor().rest_point()); },
           "The rest point now (creep + motion).")
        .def_property_readonly(
            "creep_point", [](const Element& e) { return Eigen::Vector3d(e.anchor().creep_point()); },
            "The creeping rest point without the physiological motion.")
        .def_property_readonly(
            "contact_point", [](const Element& e) { return Eigen::Vector3d(e.contact_point()); },
            "The last committed contact point on the probe.")
        .def_property_readonly(
            "contact_force", [](const Element& e) { return Eigen::Vector3d(e.contact_force_on_probe()); },
            "The force this element put on the probe at the last commit (N).")
        .def_property_readonly("config", &Element::config);
  };
  py::class_<RingElement, TissueElement, std::shared_ptr<RingElement>> ring(m, "RingElement");
  ring.def(py::init<const RingConfig&>(), py::arg("config"))
      .def_static(
          "window",
          [](double s, double length, double fade) {
            double w, dw, d2w;
            RingElement::window(s, length, fade, w, dw, d2w);
            return py::make_tuple(w, dw, d2w);
          },
          py::arg("s"), py::arg("length"), py::arg("fade"),
          "The contact window w(s) = S(s/l) S((L - s)/l) and its two derivatives.");
  anchor_props(ring);
  py::class_<PointContactElement, TissueElement, std::shared_ptr<PointContactElement>> point(m, "PointContactElement");
  point.def(py::init<const PointContactConfig&>(), py::arg("config"));
  anchor_props(point);
  py::class_<ProbeWeightElement, TissueElement, std::shared_ptr<ProbeWeightElement>>(m, "ProbeWeightElement")
      .def(py::init<const ProbeWeightConfig&>(), py::arg("config"))
      .def_property_readonly("config", &ProbeWeightElement::config);

  // ---------------------------------------------------------------- the environment
  py::class_<TissueEquilibrium>(m, "TissueEquilibrium", "The outcome of one equilibrium solve (base frame, SI).")
      .def_readonly("status", &TissueEquilibrium::status)
      .def_property_readonly("axis", [](const TissueEquilibrium& e) { return Eigen::Vector3d(e.O_axis); })
      .def_property_readonly(
          "force", [](const TissueEquilibrium& e) { return Eigen::Vector3d(e.O_force_on_wrist_n); },
          "-dE/dW on the robot at W, N (no friction).")
      .def_readonly("energy", &TissueEquilibrium::energy_j)
      .def_readonly("tangent_gradient", &TissueEquilibrium::tangent_gradient_nm, "The moment about W, N m.")
      .def_readonly("min_curvature", &TissueEquilibrium::min_curvature_nm_rad)
      .def_readonly("iterations", &TissueEquilibrium::iterations)
      .def_readonly("normal_force", &TissueEquilibrium::normal_force_n)
      .def_property_readonly("trocar_force",
                             [](const TissueEquilibrium& e) { return Eigen::Vector3d(e.O_trocar_force_on_probe_n); })
      .def_readonly("failed_element", &TissueEquilibrium::failed_element)
      .def("__repr__", [](const TissueEquilibrium& e) {
        return "TissueEquilibrium(status=" + std::string(to_string(e.status)) +
               ", iterations=" + std::to_string(e.iterations) + ", tangent_gradient=" +
               std::to_string(e.tangent_gradient_nm) + ")";
      });

  py::class_<TissueEnvironment, WristEnvironment, std::shared_ptr<TissueEnvironment>>(m, "TissueEnvironment", R"doc(
The orifice simulator: tissue elements, an optional trocar and shaft friction.
The probe axis is u* = argmin E(u; W, t) (warm-started Newton on the sphere,
converged when the moment about W is below solver.tolerance), the force on the
robot at W is -dE/dW at u* plus friction. Plug it into SimBackend/SimSession
as the environment. Usually built from a scenario file: freewrist.scenarios.load().)doc")
      .def(py::init<const TissueEnvironmentConfig&>(), py::arg("config") = TissueEnvironmentConfig())
      .def_property_readonly("config", &TissueEnvironment::config)
      .def_property_readonly("probe_length", &TissueEnvironment::probe_length_m)
      .def("add_ring", &TissueEnvironment::add_ring, py::arg("config"))
      .def("add_point_contact", &TissueEnvironment::add_point_contact, py::arg("config"))
      .def("add_probe_weight", &TissueEnvironment::add_probe_weight, py::arg("config"))
      .def(
          "add_element", [](TissueEnvironment& env, const py::object& e) { env.add_element(hold_element(e)); },
          py::arg("element"), "Any TissueElement, e.g. a Python subclass (kept alive by the environment).")
      .def("set_trocar", &TissueEnvironment::set_trocar, py::arg("config"))
      .def("set_friction", &TissueEnvironment::set_friction, py::arg("config"))
      .def("set_solver", &TissueEnvironment::set_solver, py::arg("config"))
      .def_property_readonly("elements",
                             [](const TissueEnvironment& env) {
                               py::list out;
                               for (std::size_t i = 0; i < env.element_count(); ++i) out.append(env.element(i));
                               return out;
                             })
      .def_property_readonly("has_trocar", &TissueEnvironment::has_trocar)
      .def_property_readonly("trocar_point",
                             [](const TissueEnvironment& env) { return Eigen::Vector3d(env.trocar_point()); })
      .def(
          "advance",
          [](TissueEnvironment& env, double t) {
            check_not_in_use(&env, "TissueEnvironment.advance");
            env.advance(t);
          },
          py::arg("t"), "Move creep and physiological motion to time t.")
      .def(
          "equilibrium",
          [](TissueEnvironment& env, const py::object& W, const py::object& axis_guess) {
            check_not_in_use(&env, "TissueEnvironment.equilibrium");
            TissueEquilibrium eq;
            env.equilibrium(as_vector3(W, "W"), as_vector3(axis_guess, "axis_guess"), eq);
            return eq;
          },
          py::arg("W"), py::arg("axis_guess"), "The equilibrium at the current state (changes no state).")
      .def(
          "equilibria",
          [](TissueEnvironment& env, const py::object& W, const py::object& axis_guess) {
            const MatrixX3dRowMajor Ws = as_rows3(W, "W", true);
            Eigen::Vector3d guess = as_vector3(axis_guess, "axis_guess");
            const Eigen::Index n = Ws.rows();
            MatrixX3dRowMajor axes(n, 3), forces(n, 3);
            Eigen::VectorXi status(n);
            Eigen::VectorXd energy(n);
            for (Eigen::Index k = 0; k < n; ++k) {
              TissueEquilibrium eq;
              status(k) = static_cast<int>(env.equilibrium(Ws.row(k).transpose(), guess, eq));
              axes.row(k) = eq.O_axis.transpose();
              forces.row(k) = eq.O_force_on_wrist_n.transpose();
              energy(k) = eq.energy_j;
              if (eq.status != EnvironmentStatus::kInvalidInput) guess = eq.O_axis;
            }
            return py::make_tuple(status, axes, forces, energy);
          },
          py::arg("W"), py::arg("axis_guess"),
          "Batch equilibrium() over rows of W (N, 3), each warm-started from the previous: "
          "(status (N,), axes (N, 3), forces (N, 3), energy (N,)). Changes no state.")
      .def(
          "run",
          [](TissueEnvironment& env, const py::object& t, const py::object& W, const py::object& axis0) {
            const DoubleArray ts = as_double_array(t, "t");
            const MatrixX3dRowMajor Ws = as_rows3(W, "W", true);
            if (ts.ndim() != 1 || ts.shape(0) != Ws.rows())
              throw py::value_error("t: expected shape (" + std::to_string(Ws.rows()) + ",), got " +
                                    shape_string(ts));
            Eigen::Vector3d axis = as_vector3(axis0, "axis0");
            const Eigen::Index n = Ws.rows();
            MatrixX3dRowMajor axes(n, 3), forces(n, 3);
            Eigen::VectorXi status(n);
            for (Eigen::Index k = 0; k < n; ++k) {
              EnvironmentSample s;
              s.O_probe_axis = axis;
              status(k) = static_cast<int>(env.evaluate(ts.at(k), Ws.row(k).transpose(), axis, s));
              if (status(k) != static_cast<int>(EnvironmentStatus::kInvalidInput)) axis = s.O_probe_axis;
              axes.row(k) = s.O_probe_axis.transpose();
              forces.row(k) = s.O_force_on_wrist_n.transpose();
            }
            return py::make_tuple(status, axes, forces);
          },
          py::arg("t"), py::arg("W"), py::arg("axis0"),
          "evaluate() along a W trajectory in C++ (advances the state), each tick warm-started from the "
          "previous: (status (N,), axes (N, 3), forces on W (N, 3)).")
      .def(
          "terms",
          [](TissueEnvironment& env, const py::object& W, const py::object& axis) {
            ProbeTerms t;
            if (!env.terms(as_vector3(W, "W"), as_vector3(axis, "axis"), t))
              throw py::value_error("TissueEnvironment.terms: an element failed");
            return terms_tuple(t);
          },
          py::arg("W"), py::arg("axis"), "(energy, grad_axis, hess_axis, grad_wrist, normal_force) at a pose.")
      .def(
          "reset",
          [](TissueEnvironment& env) {
            check_not_in_use(&env, "TissueEnvironment.reset");
            env.reset();
          },
          "Back to the configured state (rest points, clocks, friction).")
      .def_property_readonly("last_equilibrium", &TissueEnvironment::last_equilibrium, py::return_value_policy::copy)
      .def_property_readonly("friction_force",
                             [](const TissueEnvironment& env) { return Eigen::Vector3d(env.friction_force()); });

  m.def(
      "interaction_matrix_fd",
      [](WristEnvironment& env, const py::object& W, const py::object& axis, double probe_length, double step,
         double t) {
        if (!std::isfinite(probe_length) || !(probe_length > 0.0))
          throw py::value_error("probe_length: must be finite and > 0 m, got " + std::to_string(probe_length));
        if (!std::isfinite(step) || !(step > 0.0) || step > 0.01)
          throw py::value_error("step: must be in (0, 0.01] m, got " + std::to_string(step));
        EnvironmentStatus worst;
        const Eigen::Matrix3d J = interaction_matrix_fd(env, t, as_vector3(W, "W"), as_vector3(axis, "axis"),
                                                        probe_length, step, &worst);
        return py::make_tuple(J, worst);
      },
      py::arg("environment"), py::arg("W"), py::arg("axis"), py::arg("probe_length"), py::arg("step") = 1e-5,
      py::arg("t") = 0.0,
      "J = dT/dW (base frame) by central differences of the equilibrium tip W + L u*(W): (J, worst status).");
}

}  // namespace bindings
}  // namespace freewrist
