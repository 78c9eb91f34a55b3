// Estimators of the interaction matrix J, the insertion frame and the
// paper's batch reconstruction (freewrist/estimation/*.hpp, docs/estimation.md).
#include <cstdint>
#include <memory>
#include <sstream>
#include <string>

#include "common.hpp"
#include "freewrist/estimation/estimation.hpp"
#include "freewrist/kinematics/insertion_frame.hpp"

namespace freewrist {
namespace bindings {
namespace {

constexpr const char* kFrameNote =
    "All vectors are in the insertion frame (y along the probe axis, x and z lateral; see InsertionFrame), "
    "metres, one sample per 10 ms.";

/// The result of freewrist.reconstruct: the C++ arrays plus the estimator's name.
struct PyReconstruction {
  Reconstruction result;
  std::string estimator_name;
};

std::string matrix_repr(const Eigen::Matrix3d& J) {
  std::ostringstream os;
  os.precision(6);
  os << '[';
  for (int i = 0; i < 3; ++i) {
    os << (i ? ", [" : "[");
    for (int j = 0; j < 3; ++j) os << (j ? ", " : "") << J(i, j);
    os << ']';
  }
  os << ']';
  return os.str();
}

py::array read_only(py::array array) {
  array.attr("setflags")(py::arg("write") = false);
  return array;
}

/// (N, 3) read-only view into a row-major matrix owned by `owner`.
py::array rows3_view(const MatrixX3dRowMajor& rows, const py::object& owner) {
  const auto n = static_cast<py::ssize_t>(rows.rows());
  return read_only(py::array_t<double>({n, py::ssize_t{3}},
                                       {static_cast<py::ssize_t>(3 * sizeof(double)),
                                        static_cast<py::ssize_t>(sizeof(double))},
                                       rows.data(), owner));
}

py::dict statistics_dict(const ReconstructionStatistics& s) {
  py::dict d;
  d["count"] = s.count;
  d["mean"] = s.mean_m;
  d["std"] = s.std_m;
  d["rms"] = s.rms_m;
  d["max"] = s.max_m;
  return d;
}

/// Accepts (3,) or (N, 3); applies f row by row; returns the input's shape.
template <class F>
py::array map_rows3(const py::object& value, const char* name, F f) {
  const DoubleArray array = as_double_array(value, name);
  if (array.ndim() == 1) return py::cast(Eigen::Vector3d(f(as_vector3(array, name))));
  const MatrixX3dRowMajor rows = as_rows3(array, name, true);
  MatrixX3dRowMajor out(rows.rows(), 3);
  for (Eigen::Index k = 0; k < rows.rows(); ++k) out.row(k) = f(Eigen::Vector3d(rows.row(k).transpose())).transpose();
  return py::cast(out);
}

/// An (N, 3) float64 C-contiguous array (no copy when the input already is one).
DoubleArray rows3_array(const py::object& value, const char* name) {
  DoubleArray array = as_double_array(value, name);
  if (array.ndim() != 2 || array.shape(1) != 3)
    throw py::value_error(std::string(name) + ": expected shape (N, 3), got " + shape_string(array));
  return array;
}

EstimatorLimits limits_or_default(const py::object& limits) {
  return limits.is_none() ? EstimatorLimits{} : cast_argument<EstimatorLimits>(limits, "limits", "an EstimatorLimits or None");
}

// Estimators are held by shared_ptr, so that a Supervisor (C++) can share
// ownership of the one attached to it, whatever happens to the Python names.
template <class E>
using EstimatorClass = py::class_<E, JacobianEstimator, std::shared_ptr<E>>;

template <class E>
EstimatorClass<E> estimator_class(py::module_& m, const char* name, const std::string& doc) {
  return EstimatorClass<E>(m, name, (doc + "\n\n" + kFrameNote).c_str());
}

std::shared_ptr<JacobianEstimator> shared_clone(const JacobianEstimator& e) {
  check_not_in_use(&e, "estimator.clone");
  return std::shared_ptr<JacobianEstimator>(e.clone());
}

/// TissueMotionConfig's fields, one table for the attributes, the keyword
/// constructor and as_dict (the Python names are the C++ ones).
struct TissueMotionField {
  const char* name;
  double TissueMotionConfig::*member;
  const char* doc;
};
constexpr TissueMotionField kTissueMotionFields[] = {
    {"sample_period_s", &TissueMotionConfig::sample_period_s, "period of update() (s)"},
    {"measurement_noise_m", &TissueMotionConfig::measurement_noise_m, "std of each component of dT's noise (m)"},
    {"J_prior_std_lateral", &TissueMotionConfig::J_prior_std_lateral, "prior and bound of J's std, columns x and z"},
    {"J_prior_std_axial", &TissueMotionConfig::J_prior_std_axial, "prior and bound of J's std, column y"},
    {"J_change_per_m", &TissueMotionConfig::J_change_per_m, "how much J may change per metre of W's motion (1/m)"},
    {"J_memory_s", &TissueMotionConfig::J_memory_s, "time for J's uncertainty to relax to its prior (s; inf: never)"},
    {"breathing_amplitude_prior_m", &TissueMotionConfig::breathing_amplitude_prior_m, "prior peak amplitude (m)"},
    {"breathing_drift_m_per_sqrt_s", &TissueMotionConfig::breathing_drift_m_per_sqrt_s,
     "random walk of the breathing phasor (m per sqrt(s))"},
    {"drift_velocity_prior_m_s", &TissueMotionConfig::drift_velocity_prior_m_s, "prior std of the drift velocity (m/s)"},
    {"drift_velocity_walk_m_s_per_sqrt_s", &TissueMotionConfig::drift_velocity_walk_m_s_per_sqrt_s,
     "random walk of the drift velocity (m/s per sqrt(s))"},
    {"initial_frequency_hz", &TissueMotionConfig::initial_frequency_hz, "breathing frequency before any evidence (Hz)"},
    {"min_frequency_hz", &TissueMotionConfig::min_frequency_hz, "lowest frequency of the bank (Hz)"},
    {"max_frequency_hz", &TissueMotionConfig::max_frequency_hz, "highest frequency of the bank (Hz)"},
    {"frequency_step_hz", &TissueMotionConfig::frequency_step_hz, "spacing of the bank (Hz, at most 128 bins)"},
    {"frequency_memory_s", &TissueMotionConfig::frequency_memory_s, "memory of the bank's fits (s)"},
    {"max_tissue_speed_m_s", &TissueMotionConfig::max_tissue_speed_m_s,
     "fastest tissue motion accepted; beyond it (plus J's prior error along dW) a sample is REJECTED (m/s)"},
};

}  // namespace

void bind_estimation(py::module_& m) {
  py::enum_<EstimatorStatus>(m, "EstimatorStatus", py::arithmetic(), R"doc(
What one update did with its sample.

UPDATED: the sample was used (FixedEstimator: accepted, J constant).
SKIPPED: too little information (|dW| < r_eps, or no excitation): J unchanged
  (time updates such as the Kalman prediction or the leak still run).
REJECTED: non-finite input or a step beyond limits.max_step_m: never entered the state.
REVERTED: the update would have made J non-finite, ill-conditioned or too
  large: the last good J (and covariance) is kept.
PRIMED: first absolute sample of a sequence, stored only.
The integer values (0..4) are those of ReconstructionResult.status.)doc")
      .value("UPDATED", EstimatorStatus::kUpdated)
      .value("SKIPPED", EstimatorStatus::kSkipped)
      .value("REJECTED", EstimatorStatus::kRejected)
      .value("REVERTED", EstimatorStatus::kReverted)
      .value("PRIMED", EstimatorStatus::kPrimed);

  m.attr("SAFE_INVERSE_MIN_SINGULAR_VALUE") = kSafeInverseMinSingularValue;
  m.attr("PAPER_J_INIT") = py::cast(paper_initial_J());
  m.attr("PAPER_FIXED_RCM_J") = py::cast(paper_fixed_rcm_J());

  py::class_<EstimatorLimits>(m, "EstimatorLimits", R"doc(
Bounds shared by every estimator (validated at construction).

max_condition: a candidate J whose Frobenius condition number
  ||J||_F ||J^-1||_F exceeds it is refused (REVERTED); default 1e3
  (kappa_2 <= kappa_F <= 3 kappa_2).
max_norm: a candidate with ||J||_F above it is refused; default 1e3.
max_step_m: |dW| or |dT| above it (metres per sample) is a glitch: REJECTED; default 0.1.)doc")
      .def(py::init([](double max_condition, double max_norm, double max_step_m) {
             EstimatorLimits l;
             l.max_condition = max_condition;
             l.max_norm = max_norm;
             l.max_step_m = max_step_m;
             l.validate("EstimatorLimits");
             return l;
           }),
           py::arg("max_condition") = EstimatorLimits{}.max_condition, py::arg("max_norm") = EstimatorLimits{}.max_norm,
           py::arg("max_step_m") = EstimatorLimits{}.max_step_m)
      .def_readonly("max_condition", &EstimatorLimits::max_condition)
      .def_readonly("max_norm", &EstimatorLimits::max_norm)
      .def_readonly("max_step_m", &EstimatorLimits::max_step_m)
      .def("__repr__", [](const EstimatorLimits& l) {
        std::ostringstream os;
        os << "EstimatorLimits(max_condition=" << l.max_condition << ", max_norm=" << l.max_norm
           << ", max_step_m=" << l.max_step_m << ")";
        return os.str();
      });

  py::class_<EstimatorHealth>(m, "EstimatorHealth", "Health record of an estimator (counts since the last reset).")
      .def_readonly("updates_applied", &EstimatorHealth::updates_applied)
      .def_readonly("skipped", &EstimatorHealth::skipped)
      .def_readonly("rejected", &EstimatorHealth::rejected)
      .def_readonly("reverted", &EstimatorHealth::reverted)
      .def_readonly("primed", &EstimatorHealth::primed)
      .def_readonly("condition_number", &EstimatorHealth::condition_number, "2-norm condition number of J.")
      .def_readonly("last_innovation", &EstimatorHealth::last_innovation_m,
                    "|dT - J_{k-1} dW| of the last finite sample, metres (NaN before any).")
      .def_readonly("last_status", &EstimatorHealth::last_status)
      .def("as_dict",
           [](const EstimatorHealth& h) {
             py::dict d;
             d["updates_applied"] = h.updates_applied;
             d["skipped"] = h.skipped;
             d["rejected"] = h.rejected;
             d["reverted"] = h.reverted;
             d["primed"] = h.primed;
             d["condition_number"] = h.condition_number;
             d["last_innovation"] = h.last_innovation_m;
             d["last_status"] = to_string(h.last_status);
             return d;
           })
      .def("__repr__", [](const EstimatorHealth& h) {
        std::ostringstream os;
        os << "EstimatorHealth(updates_applied=" << h.updates_applied << ", skipped=" << h.skipped
           << ", rejected=" << h.rejected << ", reverted=" << h.reverted << ", primed=" << h.primed
           << ", condition_number=" << h.condition_number << ", last_innovation=" << h.last_innovation_m
           << ", last_status=" << to_string(h.last_status) << ")";
        return os.str();
      });

  py::class_<TissueMotionEstimate>(m, "TissueMotionEstimate", R"doc(
The tip motion the tissue makes on its own (breathing, creep) as an estimator
that models it sees it: per 10 ms sample dT_k = J dW_k + (d_k - d_{k-1}) + noise.
Insertion frame, metres, seconds. modelled is False (and the rest zero, the
frequency NaN) for the estimators that read all of dT as J dW.)doc")
      .def_readonly("modelled", &TissueMotionEstimate::modelled)
      .def_property_readonly(
          "I_displacement_m", [](const TissueMotionEstimate& t) { return Eigen::Vector3d(t.I_displacement_m); },
          "d since the start of the sequence: breathing plus drift (3,).")
      .def_property_readonly(
          "I_velocity_m_s", [](const TissueMotionEstimate& t) { return Eigen::Vector3d(t.I_velocity_m_s); },
          "d's velocity at the last sample (3,).")
      .def_property_readonly(
          "I_breathing_m", [](const TissueMotionEstimate& t) { return Eigen::Vector3d(t.I_breathing_m); },
          "The breathing part of d at the last sample (3,).")
      .def_property_readonly(
          "I_breathing_amplitude_m",
          [](const TissueMotionEstimate& t) { return Eigen::Vector3d(t.I_breathing_amplitude_m); },
          "Peak amplitude of the breathing per axis (3,).")
      .def_readonly("breathing_frequency_hz", &TissueMotionEstimate::breathing_frequency_hz)
      .def("__repr__", [](const TissueMotionEstimate& t) {
        std::ostringstream os;
        os << "TissueMotionEstimate(modelled=" << (t.modelled ? "True" : "False")
           << ", breathing_frequency_hz=" << t.breathing_frequency_hz << ")";
        return os.str();
      });

  m.def(
      "clamped_inverse",
      [](const py::object& J, double min_singular_value) {
        return clamped_inverse(as_matrix3(J, "J"), min_singular_value);
      },
      py::arg("J"), py::arg("min_singular_value") = kSafeInverseMinSingularValue,
      "Inverse of J with its singular values clamped from below (the estimators' safe_inverse).");
  m.def(
      "frobenius_condition_number", [](const py::object& J) { return frobenius_condition_number(as_matrix3(J, "J")); },
      py::arg("J"), "||J||_F ||J^-1||_F (inf when singular): the quantity the revert guard bounds.");

  // ------------------------------------------------------------------ the interface
  py::class_<JacobianEstimator, std::shared_ptr<JacobianEstimator>>(m, "JacobianEstimator", (std::string(R"doc(
Online estimator of the interaction matrix J (v_T = J v_W), the common interface.

update(dW, dT) takes one 10 ms step (deltas), update_absolute(W, T) takes the
absolute samples and differences them itself (the first call of a sequence
only stores the sample: PRIMED). Both return an EstimatorStatus and never
raise for bad data: non-finite input is REJECTED and never enters the state.
J is the current estimate, safe_inverse() its clamped inverse for targeting,
health the counters and the last innovation.)doc") + "\n\n" + kFrameNote).c_str())
      .def_property_readonly("name", &JacobianEstimator::name, "Short identifier, as used by `freewrist replay`.")
      .def(
          "update",
          [](JacobianEstimator& e, const py::object& dW, const py::object& dT) {
            check_not_in_use(&e, "estimator.update");
            return e.update(as_vector3(dW, "dW"), as_vector3(dT, "dT"));
          },
          py::arg("dW"), py::arg("dT"), "One step from deltas dW = W_k - W_{k-1}, dT = T_k - T_{k-1}.")
      .def(
          "update_absolute",
          [](JacobianEstimator& e, const py::object& W, const py::object& T) {
            check_not_in_use(&e, "estimator.update_absolute");
            return e.update_absolute(as_vector3(W, "W"), as_vector3(T, "T"));
          },
          py::arg("W"), py::arg("T"), "One step from the absolute samples W_k, T_k (first call: PRIMED).")
      .def("begin_sequence",
           [](JacobianEstimator& e) {
             check_not_in_use(&e, "estimator.begin_sequence");
             e.begin_sequence();
           },
           "Forget the stored absolute sample (the next update_absolute primes); J is kept.")
      .def(
          "reset",
          [](JacobianEstimator& e, const py::object& J0) {
            check_not_in_use(&e, "estimator.reset");
            if (J0.is_none())
              e.reset();
            else
              e.reset(as_matrix3(J0, "J0"));
          },
          py::arg("J0") = py::none(),
          "Back to the construction state (J = J0, counters, windows and covariances cleared); "
          "with J0, start from that one instead (validated: ConfigError).")
      .def_property_readonly(
          "J",
          [](const JacobianEstimator& e) {
            check_not_in_use(&e, "estimator.J");
            return Eigen::Matrix3d(e.J());
          },
          "The current estimate (3, 3).")
      .def_property_readonly(
          "J0", [](const JacobianEstimator& e) { return Eigen::Matrix3d(e.J0()); }, "The initial estimate (3, 3).")
      .def("safe_inverse",
           [](const JacobianEstimator& e, double min_singular_value) {
             check_not_in_use(&e, "estimator.safe_inverse");
             return e.safe_inverse(min_singular_value);
           },
           py::arg("min_singular_value") = kSafeInverseMinSingularValue,
           "Inverse of J with singular values clamped below at min_singular_value (default "
           "SAFE_INVERSE_MIN_SINGULAR_VALUE = 0.05): the exact inverse when J is well conditioned, "
           "never a gain above 1 / min_singular_value.")
      .def_property_readonly("health",
                             [](const JacobianEstimator& e) {
                               check_not_in_use(&e, "estimator.health");
                               return e.health();
                             })
      .def_property_readonly("tissue_motion", &JacobianEstimator::tissue_motion,
                             "The tissue's own motion as this estimator sees it (TissueMotionEstimate).")
      .def_property_readonly("r_eps", &JacobianEstimator::r_eps, "Skip threshold on |dW| (m per sample).")
      .def_property_readonly("limits", &JacobianEstimator::limits)
      .def_property_readonly("has_sample", &JacobianEstimator::has_sample)
      .def("clone", &shared_clone, "An independent copy in the current state.")
      .def("__copy__", &shared_clone)
      .def(
          "__deepcopy__", [](const JacobianEstimator& e, const py::object&) { return shared_clone(e); }, py::arg("memo"))
      .def("__repr__", [](const py::object& self) {
        const auto& e = self.cast<const JacobianEstimator&>();
        return std::string("<") + py::str(py::type::of(self).attr("__name__")).cast<std::string>() + " name='" +
               e.name() + "' J=" + matrix_repr(e.J()) + ">";
      });

  // ------------------------------------------------------------------ the estimators
  estimator_class<FixedEstimator>(m, "FixedEstimator",
                                  "Constant J: the fixed lever arm / fixed RCM baseline (e.g. PAPER_FIXED_RCM_J). "
                                  "update() accepts a sample (UPDATED) without changing J.")
      .def(py::init([](const py::object& J0, double r_eps, const py::object& limits) {
             return FixedEstimator(as_matrix3(J0, "J0"), r_eps, limits_or_default(limits));
           }),
           py::arg("J0"), py::arg("r_eps") = 1e-4, py::arg("limits") = py::none());

  estimator_class<AdaptiveLeverArmEstimator>(m, "AdaptiveLeverArmEstimator", R"doc(
Adaptable Lever Arm Model (paper Eq. 5-7, Algorithm 1): J = diag(Jxx, 1, Jzz).

For |dW| >= r_eps: Jaa_inst = dT_a / dW_a on the lateral axes a = x, z (least
squares over the last `window` usable samples when window > 1, Eq. 6), then
Jaa = (1 - lam) Jaa + lam Jaa_inst (Eq. 7). An axis whose |dW_a| (window:
sqrt(sum dW_a^2)) is below axis_eps keeps its value; axis_eps = 0 is Algorithm
1 as printed. J0 must be diag(Jxx, 1, Jzz).)doc")
      .def(py::init([](const py::object& J0, double lam, double r_eps, int window, double axis_eps,
                       const py::object& limits) {
             return AdaptiveLeverArmEstimator(as_matrix3(J0, "J0"), lam, r_eps, window, axis_eps,
                                              limits_or_default(limits));
           }),
           py::arg("J0"), py::arg("lam") = 0.6, py::arg("r_eps") = 1e-4, py::arg("window") = 1,
           py::arg("axis_eps") = 1e-5, py::arg("limits") = py::none())
      .def_property_readonly("lam", &AdaptiveLeverArmEstimator::lam)
      .def_property_readonly("window", &AdaptiveLeverArmEstimator::window)
      .def_property_readonly("axis_eps", &AdaptiveLeverArmEstimator::axis_eps)
      .def_property_readonly("window_fill", &AdaptiveLeverArmEstimator::window_fill);

  estimator_class<BroydenEstimator>(m, "BroydenEstimator", R"doc(
Broyden update of the full 3x3 J (paper Eq. 10-13, Algorithm 2).

For |dW| >= r_eps: J += alpha (dT - J dW) dW^T / |dW|^2; otherwise J is unchanged.
alpha in (0, 1] (paper: 0.5), r_eps in metres per 10 ms (paper: 1e-4).)doc")
      .def(py::init([](const py::object& J0, double alpha, double r_eps, const py::object& limits) {
             return BroydenEstimator(as_matrix3(J0, "J0"), alpha, r_eps, limits_or_default(limits));
           }),
           py::arg("J0"), py::arg("alpha") = 0.5, py::arg("r_eps") = 1e-4, py::arg("limits") = py::none())
      .def_property_readonly("alpha", &BroydenEstimator::alpha);

  estimator_class<RlsEstimator>(m, "RlsEstimator", R"doc(
Recursive least squares on the full 3x3 J with a forgetting factor.

g = P dW / (forgetting + dW^T P dW); J += (dT - J dW) g^T; P = (P - g dW^T P) / forgetting,
with trace(P) capped at max_trace (default 3 p0) against windup. Memory about
1 / (1 - forgetting) samples; p0 in 1/m^2 (1e6: a 1 mm first step halves the error).)doc")
      .def(py::init([](const py::object& J0, double forgetting, double p0, double r_eps, const py::object& max_trace,
                       const py::object& limits) {
             return RlsEstimator(as_matrix3(J0, "J0"), forgetting, p0, r_eps,
                                 max_trace.is_none() ? 0.0 : cast_argument<double>(max_trace, "max_trace", "a number or None"), limits_or_default(limits));
           }),
           py::arg("J0"), py::arg("forgetting") = 0.99, py::arg("p0") = 1e6, py::arg("r_eps") = 1e-4,
           py::arg("max_trace") = py::none(), py::arg("limits") = py::none())
      .def_property_readonly("forgetting", &RlsEstimator::forgetting)
      .def_property_readonly("p0", &RlsEstimator::p0)
      .def_property_readonly("max_trace", &RlsEstimator::max_trace)
      .def_property_readonly(
          "covariance", [](const RlsEstimator& e) { return Eigen::Matrix3d(e.covariance()); },
          "P (3, 3), 1/m^2, shared by the rows of J.");

  estimator_class<KalmanEstimator>(m, "KalmanEstimator", R"doc(
Kalman filter on vec(J) (9 states, row-major), random-walk model.

Every call: P += process_noise I (prediction). For |dW| >= r_eps: measurement
dT = (I3 kron dW^T) vec(J) + v, v ~ N(0, measurement_noise I3), Joseph-form update.
process_noise: variance of each entry's change per update; measurement_noise:
variance of each component of dT (m^2); p0: initial variance of each entry.)doc")
      .def(py::init([](const py::object& J0, double process_noise, double measurement_noise, double p0, double r_eps,
                       const py::object& limits) {
             return KalmanEstimator(as_matrix3(J0, "J0"), process_noise, measurement_noise, p0, r_eps,
                                    limits_or_default(limits));
           }),
           py::arg("J0"), py::arg("process_noise") = 1e-6, py::arg("measurement_noise") = 1e-10, py::arg("p0") = 0.1,
           py::arg("r_eps") = 1e-4, py::arg("limits") = py::none())
      .def_property_readonly("process_noise", &KalmanEstimator::process_noise)
      .def_property_readonly("measurement_noise", &KalmanEstimator::measurement_noise)
      .def_property_readonly("p0", &KalmanEstimator::p0)
      .def_property_readonly(
          "covariance", [](const KalmanEstimator& e) { return Matrix9d(e.covariance()); },
          "Covariance of vec(J) (9, 9), row-major order: index 3 i + j is J[i, j].")
      .def_property_readonly("J_std", &KalmanEstimator::J_std, "Standard deviation of each entry of J (3, 3).");

  estimator_class<LeakyBroydenEstimator>(m, "LeakyBroydenEstimator", R"doc(
Broyden with leakage toward a prior J (default: J0).

Every call: J += leak (J_prior - J) (relaxation, time constant about
period / leak); then for |dW| >= r_eps the Broyden step of BroydenEstimator.
Without excitation the estimate returns to the model instead of freezing.
leak = 0 is BroydenEstimator exactly.)doc")
      .def(py::init([](const py::object& J0, double alpha, double leak, double r_eps, const py::object& J_prior,
                       const py::object& limits) {
             const Eigen::Matrix3d j0 = as_matrix3(J0, "J0");
             const Eigen::Matrix3d prior = J_prior.is_none() ? j0 : as_matrix3(J_prior, "J_prior");
             return LeakyBroydenEstimator(j0, prior, alpha, leak, r_eps, limits_or_default(limits));
           }),
           py::arg("J0"), py::arg("alpha") = 0.5, py::arg("leak") = 1e-3, py::arg("r_eps") = 1e-4,
           py::arg("J_prior") = py::none(), py::arg("limits") = py::none())
      .def_property_readonly("alpha", &LeakyBroydenEstimator::alpha)
      .def_property_readonly("leak", &LeakyBroydenEstimator::leak)
      .def_property_readonly("J_prior",
                             [](const LeakyBroydenEstimator& e) { return Eigen::Matrix3d(e.J_prior()); });

  {
    auto config = py::class_<TissueMotionConfig>(m, "TissueMotionConfig", R"doc(
Parameters of TissueMotionEstimator (docs/estimation.md gives each default's reason).

TissueMotionConfig(**fields): every field is a keyword (the C++ name, unit
suffix included); unknown names raise TypeError, bad values ConfigError naming
the field (validated on construction and by validate()).)doc");
    config.def(py::init([](const py::kwargs& kwargs) {
                 TissueMotionConfig c;
                 for (const auto& item : kwargs) {
                   const std::string key = py::str(item.first);
                   bool known = false;
                   for (const TissueMotionField& f : kTissueMotionFields) {
                     if (key == f.name) {
                       c.*(f.member) = item.second.cast<double>();
                       known = true;
                     }
                   }
                   if (!known) throw py::type_error("TissueMotionConfig: unknown field '" + key + "'");
                 }
                 c.validate("TissueMotionConfig");
                 return c;
               }))
        .def("validate", [](const TissueMotionConfig& c) { c.validate("TissueMotionConfig"); },
             "Raise ConfigError naming the first invalid field.")
        .def("as_dict",
             [](const TissueMotionConfig& c) {
               py::dict d;
               for (const TissueMotionField& f : kTissueMotionFields) d[f.name] = c.*(f.member);
               return d;
             })
        .def("__repr__", [](const TissueMotionConfig& c) {
          std::ostringstream os;
          os << "TissueMotionConfig(";
          bool first = true;
          for (const TissueMotionField& f : kTissueMotionFields) {
            os << (first ? "" : ", ") << f.name << "=" << c.*(f.member);
            first = false;
          }
          os << ")";
          return os.str();
        });
    for (const TissueMotionField& f : kTissueMotionFields) config.def_readwrite(f.name, f.member, f.doc);
  }

  estimator_class<TissueMotionEstimator>(m, "TissueMotionEstimator", R"doc(
J together with the tissue's own motion (breathing, creep): v_T = J v_W + d(t).

Per sample and axis i: dT_i = J_i. dW + (c_i,k - c_i,k-1) + v_i dt + noise, the
breathing [c_i, s_i] a phasor rotating at the estimated frequency, v_i a
random-walk drift velocity; one shared 6x6 covariance for the three state
columns [J_i0, J_i1, J_i2, c_i, s_i, v_i] (`state`, `covariance`). J learns only
along the motion (|dW| < r_eps: the tissue states alone, J unchanged, SKIPPED);
the frequency is the peak of a bank of least-squares fits over
[min, max]_frequency_hz on dT - J dW. tissue_motion gives d, its velocity, the breathing, its
amplitude and frequency. config: a TissueMotionConfig (default: the documented
defaults).)doc")
      .def(py::init([](const py::object& J0, const py::object& config, double r_eps, const py::object& limits) {
             return TissueMotionEstimator(as_matrix3(J0, "J0"),
                                          config.is_none() ? TissueMotionConfig{} : config.cast<TissueMotionConfig>(),
                                          r_eps, limits_or_default(limits));
           }),
           py::arg("J0"), py::arg("config") = py::none(), py::arg("r_eps") = 1e-4, py::arg("limits") = py::none())
      .def_property_readonly("config", &TissueMotionEstimator::config)
      .def_property_readonly(
          "state", [](const TissueMotionEstimator& e) { return TissueMotionEstimator::StateMatrix(e.state()); },
          "(6, 3): column i = [J_i0, J_i1, J_i2, c_i, s_i, v_i] for axis i.")
      .def_property_readonly(
          "covariance", [](const TissueMotionEstimator& e) { return TissueMotionEstimator::Matrix6d(e.covariance()); },
          "(6, 6): the covariance shared by the three state columns.")
      .def_property_readonly("breathing_frequency_hz", &TissueMotionEstimator::breathing_frequency_hz,
                             "The frequency the phasors rotate at (Hz).")
      .def_property_readonly(
          "bin_frequencies_hz",
          [](const TissueMotionEstimator& e) {
            Eigen::VectorXd f(e.frequency_bins());
            for (int j = 0; j < e.frequency_bins(); ++j) f(j) = e.bin_frequency_hz(j);
            return f;
          },
          "Centre frequencies of the bank (Hz).")
      .def_property_readonly(
          "bin_powers",
          [](const TissueMotionEstimator& e) {
            Eigen::VectorXd p(e.frequency_bins());
            for (int j = 0; j < e.frequency_bins(); ++j) p(j) = e.bin_power(j);
            return p;
          },
          "Power of each bin summed over the axes (m^2, exponentially weighted).");

  estimator_class<FulcrumEstimator>(m, "FulcrumEstimator", R"doc(
Fulcrum (trocar) estimator: least-squares pivot of the last `window` probe axes
(lines through W along T - W), and J = the lever arm of that pivot:
J = u u^T + (1 - L / d) (I - u u^T), u the probe axis, L = |T - W|, d the
pivot's distance from W along u; in the insertion frame diag(-(L-d)/d, 1, -(L-d)/d).
Use update_absolute(W, T) (update(dW, dT) integrates from W = 0,
T = (0, probe_length, 0)). SKIPPED while the axes spread less than min_spread (rad).)doc")
      .def(py::init([](const py::object& J0, int window, double r_eps, double min_spread, double probe_length,
                       const py::object& limits) {
             return FulcrumEstimator(as_matrix3(J0, "J0"), window, r_eps, min_spread, probe_length,
                                     limits_or_default(limits));
           }),
           py::arg("J0"), py::arg("window") = 50, py::arg("r_eps") = 1e-4,
           py::arg("min_spread") = FulcrumEstimator::kDefaultMinSpreadRad, py::arg("probe_length") = 0.25,
           py::arg("limits") = py::none())
      .def_property_readonly("window", &FulcrumEstimator::window)
      .def_property_readonly("window_fill", &FulcrumEstimator::window_fill)
      .def_property_readonly("min_spread", &FulcrumEstimator::min_spread_rad)
      .def_property_readonly("probe_length", &FulcrumEstimator::probe_length_m)
      .def_property_readonly("has_pivot", &FulcrumEstimator::has_pivot)
      .def_property_readonly(
          "pivot", [](const FulcrumEstimator& e) { return Eigen::Vector3d(e.pivot()); },
          "Last accepted pivot point (3,) (NaN before any).")
      .def_property_readonly("spread", &FulcrumEstimator::spread_rad, "Angular spread of the window at the last fit (rad).")
      .def_static(
          "lever_arm_jacobian",
          [](const py::object& W, const py::object& T, const py::object& pivot) {
            return FulcrumEstimator::lever_arm_jacobian(as_vector3(W, "W"), as_vector3(T, "T"),
                                                        as_vector3(pivot, "pivot"));
          },
          py::arg("W"), py::arg("T"), py::arg("pivot"), "The lever-arm J of a pivot for a probe from W to T.");

  // ------------------------------------------------------------------ insertion frame
  py::class_<InsertionFrame>(m, "InsertionFrame", R"doc(
The paper's insertion frame: y along the probe axis (W -> T), x and z lateral.

From the probe axis at a reference instant: y = axis, z = the reference up
(base +z) made orthogonal to y, x = y cross z; when the axis is within ~5.7 deg
of up, the base axis least aligned with it replaces up (used_fallback).
I_v = R_IO O_v for vectors, I_p = R_IO (O_p - origin) for points,
I_J = R_IO O_J R_IO^T for interaction matrices.)doc")
      .def(py::init<>(), "The identity frame (insertion = base).")
      .def_static(
          "from_probe_axis",
          [](const py::object& axis, const py::object& up, const py::object& origin) {
            return InsertionFrame::from_probe_axis(as_vector3(axis, "axis"), as_vector3(up, "up"),
                                                   as_vector3(origin, "origin"));
          },
          py::arg("axis"), py::arg("up") = Eigen::Vector3d::UnitZ().eval(),
          py::arg("origin") = Eigen::Vector3d::Zero().eval(), "Frame from a probe axis (base frame).")
      .def_static(
          "from_points",
          [](const py::object& W, const py::object& T, const py::object& up) {
            return InsertionFrame::from_points(as_vector3(W, "W"), as_vector3(T, "T"), as_vector3(up, "up"));
          },
          py::arg("W"), py::arg("T"), py::arg("up") = Eigen::Vector3d::UnitZ().eval(),
          "Frame from W and T at the reference instant (axis T - W, origin W).")
      .def_property_readonly(
          "R_IO", [](const InsertionFrame& f) { return Eigen::Matrix3d(f.R_IO()); }, "Rotation base -> insertion.")
      .def_property_readonly("R_OI", &InsertionFrame::R_OI, "Rotation insertion -> base.")
      .def_property_readonly(
          "origin", [](const InsertionFrame& f) { return Eigen::Vector3d(f.origin()); }, "Origin (base frame).")
      .def_property_readonly("axis", &InsertionFrame::axis, "y_I in base coordinates.")
      .def_property_readonly("used_fallback", &InsertionFrame::used_fallback)
      .def(
          "vector_to_insertion",
          [](const InsertionFrame& f, const py::object& v) {
            return map_rows3(v, "v", [&f](const Eigen::Vector3d& x) { return f.vector_to_insertion(x); });
          },
          py::arg("v"), "R_IO v for (3,) or (N, 3).")
      .def(
          "vector_to_base",
          [](const InsertionFrame& f, const py::object& v) {
            return map_rows3(v, "v", [&f](const Eigen::Vector3d& x) { return f.vector_to_base(x); });
          },
          py::arg("v"), "R_OI v for (3,) or (N, 3).")
      .def(
          "point_to_insertion",
          [](const InsertionFrame& f, const py::object& p) {
            return map_rows3(p, "p", [&f](const Eigen::Vector3d& x) { return f.point_to_insertion(x); });
          },
          py::arg("p"), "R_IO (p - origin) for (3,) or (N, 3).")
      .def(
          "point_to_base",
          [](const InsertionFrame& f, const py::object& p) {
            return map_rows3(p, "p", [&f](const Eigen::Vector3d& x) { return f.point_to_base(x); });
          },
          py::arg("p"), "R_OI p + origin for (3,) or (N, 3).")
      .def(
          "J_to_insertion",
          [](const InsertionFrame& f, const py::object& J) { return f.J_to_insertion(as_matrix3(J, "J")); },
          py::arg("J"), "R_IO J R_IO^T.")
      .def(
          "J_to_base", [](const InsertionFrame& f, const py::object& J) { return f.J_to_base(as_matrix3(J, "J")); },
          py::arg("J"), "R_IO^T J R_IO.");

  // ------------------------------------------------------------------ reconstruction
  py::class_<ReconstructionStatistics>(m, "ReconstructionStatistics",
                                       "Statistics of the per-sample error norm |e_k| over all samples, metres.")
      .def_readonly("count", &ReconstructionStatistics::count)
      .def_readonly("mean", &ReconstructionStatistics::mean_m, "Mean of |e_k| (the paper's figure).")
      .def_readonly("std", &ReconstructionStatistics::std_m, "Population standard deviation of |e_k|.")
      .def_readonly("rms", &ReconstructionStatistics::rms_m, "sqrt(mean |e_k|^2).")
      .def_readonly("max", &ReconstructionStatistics::max_m, "max |e_k|.")
      .def("as_dict", &statistics_dict)
      .def("__repr__", [](const ReconstructionStatistics& s) {
        std::ostringstream os;
        os.precision(4);
        os << "ReconstructionStatistics(count=" << s.count << ", mean=" << s.mean_m * 1e3 << " mm, std="
           << s.std_m * 1e3 << " mm, rms=" << s.rms_m * 1e3 << " mm, max=" << s.max_m * 1e3 << " mm)";
        return os.str();
      });

  m.def(
      "reconstruction_statistics",
      [](const py::object& error) { return reconstruction_statistics(as_rows3(error, "error")); }, py::arg("error"),
      "Mean, std (population), RMS and max of the row norms of an (N, 3) error array.");

  py::class_<PyReconstruction>(m, "ReconstructionResult", R"doc(
Result of reconstruct(): read-only arrays, a posteriori as the paper prints it
and a priori beside them.

T_rec, error (N, 3): T_rec[k] = T_rec[k-1] + J_k dW_k, error = T - T_rec.
T_rec_apriori, error_apriori (N, 3): with J_{k-1} dW_k (what a controller has).
J_history (N, 3, 3): J_k after sample k. status (N,) uint8: EstimatorStatus values.
statistics, statistics_apriori: ReconstructionStatistics of |error|.)doc")
      .def_property_readonly("T_rec", [](const py::object& self) {
        return rows3_view(self.cast<const PyReconstruction&>().result.T_rec, self);
      })
      .def_property_readonly("error", [](const py::object& self) {
        return rows3_view(self.cast<const PyReconstruction&>().result.error, self);
      })
      .def_property_readonly("T_rec_apriori", [](const py::object& self) {
        return rows3_view(self.cast<const PyReconstruction&>().result.T_rec_apriori, self);
      })
      .def_property_readonly("error_apriori", [](const py::object& self) {
        return rows3_view(self.cast<const PyReconstruction&>().result.error_apriori, self);
      })
      .def_property_readonly("J_history",
                             [](const py::object& self) {
                               const auto& h = self.cast<const PyReconstruction&>().result.J_history;
                               const auto n = static_cast<py::ssize_t>(h.rows());
                               const auto d = static_cast<py::ssize_t>(sizeof(double));
                               return read_only(py::array_t<double>({n, py::ssize_t{3}, py::ssize_t{3}},
                                                                    {9 * d, 3 * d, d}, h.data(), self));
                             })
      .def_property_readonly("status",
                             [](const py::object& self) {
                               const auto& s = self.cast<const PyReconstruction&>().result.status;
                               static_assert(sizeof(EstimatorStatus) == 1, "status is viewed as uint8");
                               return read_only(py::array_t<std::uint8_t>(
                                   {static_cast<py::ssize_t>(s.size())}, {py::ssize_t{1}},
                                   reinterpret_cast<const std::uint8_t*>(s.data()), self));
                             })
      .def_property_readonly("statistics",
                             [](const PyReconstruction& r) { return r.result.statistics; })
      .def_property_readonly("statistics_apriori",
                             [](const PyReconstruction& r) { return r.result.statistics_apriori; })
      .def_property_readonly("estimator_name", [](const PyReconstruction& r) { return r.estimator_name; })
      .def("status_counts",
           [](const PyReconstruction& r) {
             std::uint64_t counts[5] = {0, 0, 0, 0, 0};
             for (const EstimatorStatus s : r.result.status) ++counts[static_cast<int>(s)];
             py::dict d;
             for (int i = 0; i < 5; ++i) d[to_string(static_cast<EstimatorStatus>(i))] = counts[i];
             return d;
           },
           "Number of samples per status, keyed by name (UPDATED, SKIPPED, ...).")
      .def("__len__", [](const PyReconstruction& r) { return r.result.size(); });

  m.def(
      "reconstruct",
      [](JacobianEstimator& estimator, const py::object& W, const py::object& T, bool reset) {
        // Zero-copy views of C-contiguous float64 input (other input is converted once).
        const DoubleArray W_array = rows3_array(W, "W");
        const DoubleArray T_array = rows3_array(T, "T");
        if (W_array.shape(0) != T_array.shape(0))
          throw py::value_error("T: expected shape (" + std::to_string(W_array.shape(0)) + ", 3) like W, got " +
                                shape_string(T_array));
        const Eigen::Map<const MatrixX3dRowMajor> I_W(W_array.data(), W_array.shape(0), 3);
        const Eigen::Map<const MatrixX3dRowMajor> I_T(T_array.data(), T_array.shape(0), 3);
        check_not_in_use(&estimator, "reconstruct");
        auto out = std::make_unique<PyReconstruction>();
        out->estimator_name = estimator.name();
        // With the GIL held: the estimator is MUTATED, and another Python
        // thread must not see it (or mutate it) halfway through.
        reconstruct_into(estimator, I_W, I_T, out->result, reset);
        return out;
      },
      py::arg("estimator"), py::arg("W"), py::arg("T"), py::arg("reset") = true, R"doc(
The paper's reconstruction (Algorithms 1-2) of T from W, in one C++ batch call.

W, T: (N, 3) samples 10 ms apart, insertion frame, finite (ValueError otherwise).
The estimator is driven with update_absolute() and is MUTATED: it ends in its
final state (estimator.J == result.J_history[-1]). reset=True (default) first
resets it to its J0, so repeated runs give the same result; reset=False warm-
starts from its current J. Pass estimator.clone() to keep the original.
Returns a ReconstructionResult.)doc");

  // ------------------------------------------------------------------ the registry
  m.def(
      "estimator_names",
      [] {
        py::list names;
        for (const std::string& name : estimator_names()) names.append(name);
        return names;
      },
      "Every estimator's name, as make_estimator, freewrist-rt --estimator, replay and the studies take it.");
  m.def(
      "make_estimator",
      [](const std::string& name, const py::object& J0, const py::kwargs& parameters) {
        EstimatorParameters p;
        const auto number = [](const py::handle& v, const char* key) {
          return cast_argument<double>(v, key, "a number or None");
        };
        const auto count = [](const py::handle& v, const char* key) {
          if (py::isinstance<py::bool_>(v)) throw py::type_error(std::string(key) + ": expected an integer or None, got bool");
          return cast_argument<int>(v, key, "an integer or None");
        };
        for (const auto& item : parameters) {
          const std::string key = py::str(item.first);
          const py::handle v = item.second;
          if (v.is_none()) continue;  // None: the estimator's default
          if (key == "r_eps") p.r_eps = number(v, "r_eps");
          else if (key == "alpha") p.alpha = number(v, "alpha");
          else if (key == "lam") p.lam = number(v, "lam");
          else if (key == "alam_window") p.alam_window = count(v, "alam_window");
          else if (key == "forgetting") p.forgetting = number(v, "forgetting");
          else if (key == "process_noise") p.process_noise = number(v, "process_noise");
          else if (key == "measurement_noise") p.measurement_noise = number(v, "measurement_noise");
          else if (key == "leak") p.leak = number(v, "leak");
          else if (key == "fulcrum_window") p.fulcrum_window = count(v, "fulcrum_window");
          else if (key == "tissue_motion")
            p.tissue_motion = cast_argument<TissueMotionConfig>(v, "tissue_motion", "a TissueMotionConfig or None");
          else
            throw py::type_error("make_estimator: unknown parameter '" + key +
                                 "' (r_eps, alpha, lam, alam_window, forgetting, process_noise, measurement_noise, "
                                 "leak, fulcrum_window, tissue_motion)");
        }
        return std::shared_ptr<JacobianEstimator>(make_estimator(name, as_matrix3(J0, "J0"), p));
      },
      py::arg("name"), py::arg("J0"), R"doc(
A new estimator by name (estimator_names()), J0 in the insertion frame: the one
registry of freewrist-rt, replay and the studies. Keyword parameters, None or
absent: the estimator's default; one an estimator does not have is ignored:
r_eps, alpha (broyden, leaky-broyden), lam and alam_window (alam), forgetting
(rls), process_noise and measurement_noise (kalman), leak (leaky-broyden),
fulcrum_window (fulcrum), tissue_motion (a TissueMotionConfig). ConfigError for
an unknown name or an out-of-range value; TypeError for a wrong type or an
unknown keyword.)doc");
}

}  // namespace bindings
}  // namespace freewrist
