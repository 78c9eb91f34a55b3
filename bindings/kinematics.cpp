#include "common.hpp"

#include <limits>

#include "freewrist/kinematics/kinematics.hpp"

namespace freewrist {
namespace bindings {
namespace {

// q of length 3 (q1..q3) or 6 (q1..q6, the passive part ignored).
Eigen::Vector3d active_part(const py::handle& value, const char* name) {
  if (const double* data = exact_vector_data(value, 3)) return Eigen::Vector3d(data[0], data[1], data[2]);
  if (const double* data = exact_vector_data(value, 6)) return Eigen::Vector3d(data[0], data[1], data[2]);
  const DoubleArray array = as_double_array(value, name);
  if (array.ndim() != 1 || (array.shape(0) != 3 && array.shape(0) != 6))
    throw py::value_error(std::string(name) + ": expected shape (3,) or (6,), got " + shape_string(array));
  return Eigen::Vector3d(array.at(0), array.at(1), array.at(2));
}

}  // namespace

void bind_kinematics(py::module_& m) {
  py::enum_<WristIkStatus>(m, "WristIkStatus", "Outcome of solving the passive wrist angles for a probe axis.")
      .value("OK", WristIkStatus::kOk)
      .value("SINGULAR", WristIkStatus::kSingular)
      .value("UNREACHABLE", WristIkStatus::kUnreachable)
      .value("INVALID_INPUT", WristIkStatus::kInvalidInput);

  py::class_<ArmKinematics>(m, "ArmKinematics", R"doc(
What a control tick needs of the kinematics at one state (Kinematics.kinematics):
O_W (3,), O_T (3,), wrist_jacobian (3, 3) = dW/dq, gravity_torque (3,); base frame.
Each attribute returns a new array.)doc")
      .def_property_readonly("O_W", [](const ArmKinematics& a) { return to_array(a.O_W); }, "Wrist centre W, m.")
      .def_property_readonly("O_T", [](const ArmKinematics& a) { return to_array(a.O_T); }, "Probe tip T, m.")
      .def_property_readonly("wrist_jacobian", [](const ArmKinematics& a) { return to_array(a.wrist_jacobian); },
                             "J_W = dW/d(q1, q2, q3).")
      .def_property_readonly("gravity_torque", [](const ArmKinematics& a) { return to_array(a.gravity_torque); },
                             "g(q), N m.");

  py::class_<ArmDynamics>(m, "ArmDynamics", R"doc(
The arm's equations of motion at one state (Kinematics.dynamics):
M(q) qdd + C(q, qd) qd + g(q) = tau + J_W^T f_W. mass_matrix (3, 3),
bias_torque (3,) = C qd + g, wrist_jacobian (3, 3), O_W (3,). Each attribute
returns a new array.)doc")
      .def_property_readonly("mass_matrix", [](const ArmDynamics& d) { return to_array(d.mass_matrix); },
                             "M(q), kg m^2.")
      .def_property_readonly("bias_torque", [](const ArmDynamics& d) { return to_array(d.bias_torque); },
                             "C(q, qd) qd + g(q), N m.")
      .def_property_readonly("wrist_jacobian", [](const ArmDynamics& d) { return to_array(d.wrist_jacobian); },
                             "J_W = dW/d(q1, q2, q3).")
      .def_property_readonly("O_W", [](const ArmDynamics& d) { return to_array(d.O_W); }, "Wrist centre W, m.");

  py::class_<Kinematics>(m, "Kinematics", R"doc(
Kinematics and dynamics of Apollo on Orocos KDL (the very code of the robot).

All positions in metres, angles in radians, in the robot base frame. Not
thread-safe: one Kinematics per thread.
)doc")
      .def(py::init<const ApolloModel&>(), py::arg("model") = ApolloModel())
      .def_property_readonly("model", &Kinematics::model)
      .def(
          "wrist_position",
          [](Kinematics& k, const py::handle& q) { return to_array(k.wrist_position(active_part(q, "q"))); }, py::arg("q"),
          "Wrist centre W (3,) from q of length 3 or 6.")
      .def(
          "tip_position", [](Kinematics& k, const py::handle& q) { return to_array(k.tip_position(as_vector6(q, "q"))); },
          py::arg("q"), "Probe tip T (3,) from q1..q6.")
      .def(
          "probe_axis", [](Kinematics& k, const py::handle& q) { return to_array(k.probe_axis(as_vector6(q, "q"))); },
          py::arg("q"), "Unit probe axis W -> T (3,) from q1..q6.")
      .def(
          "frame",
          [](Kinematics& k, const py::object& q, int index) {
            if (index < 0 || index > kNumJoints + 1)
              throw py::value_error("frame: index must be 0..7 (7 is the probe tip frame)");
            return Eigen::Matrix4d(k.frame_in_base(as_vector6(q, "q"), index).matrix());
          },
          py::arg("q"), py::arg("index"),
          "4x4 pose of frame index (0..6; 7 = probe tip) in the base frame, from q1..q6 (q first, as every method).")
      .def(
          "wrist_jacobian",
          [](Kinematics& k, const py::handle& q) { return to_array(k.wrist_jacobian(active_part(q, "q"))); },
          py::arg("q"), "J_W = dW/d(q1,q2,q3), (3, 3), from q of length 3 or 6.")
      .def(
          "wrist_jacobian_condition",
          [](Kinematics& k, const py::object& q) {
            return Kinematics::condition_number(k.wrist_jacobian(active_part(q, "q")));
          },
          py::arg("q"), "2-norm condition number of J_W.")
      .def(
          "gravity_torque",
          [](Kinematics& k, const py::handle& q) { return to_array(k.gravity_torque(active_part(q, "q"))); },
          py::arg("q"), "Joint torques holding the arm against gravity (3,).")
      .def(
          "mass_matrix", [](Kinematics& k, const py::handle& q) { return to_array(k.mass_matrix(active_part(q, "q"))); },
          py::arg("q"), "Joint-space inertia of the motorised joints (3, 3).")
      .def(
          "chain_gravity_torque",
          [](Kinematics& k, const py::handle& q) { return to_array(k.chain_gravity_torque(as_vector6(q, "q"))); }, py::arg("q"),
          "The whole chain's rigid-body gravity torque (6,) from q1..q6 (every body with its mass properties, as a "
          "URDF tool computes it; joints 4-6: the moments the tissue or hand supply).")
      .def(
          "chain_mass_matrix",
          [](Kinematics& k, const py::handle& q) { return to_array(k.chain_mass_matrix(as_vector6(q, "q"))); }, py::arg("q"),
          "The whole chain's joint-space inertia (6, 6) from q1..q6.")
      .def(
          "coriolis_torque",
          [](Kinematics& k, const py::handle& q, const py::handle& qd) {
            return to_array(k.coriolis_torque(active_part(q, "q"), as_vector3(qd, "qd")));
          },
          py::arg("q"), py::arg("qd"), "C(q, qd) qd (3,).")
      .def(
          "passive_angles_for_axis",
          [](Kinematics& k, const py::object& q_active, const py::object& axis, const py::object& reference) {
            const Eigen::Vector3d qa = active_part(q_active, "q_active");
            const Eigen::Vector3d u = as_vector3(axis, "axis");
            const Eigen::Vector3d ref = reference.is_none() ? Eigen::Vector3d::Zero()
                                                            : as_vector3(reference, "reference");
            Eigen::Vector3d out = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
            const WristIkStatus status = k.passive_angles_for_axis(qa, u, ref, out);
            return py::make_tuple(out, status);
          },
          py::arg("q_active"), py::arg("axis"), py::arg("reference") = py::none(),
          R"doc(Passive angles (q4, q5, q6) that point the probe along axis.

Returns (angles, status). Of the two solutions, the one nearest reference
(default zeros) is chosen; q6 keeps its reference value. status SINGULAR: the
axis is on the border of the reachable band (45 or 135 deg from z4);
UNREACHABLE: outside it, the angles are the nearest border solution;
INVALID_INPUT: the angles are NaN.)doc")
      .def(
          "kinematics",
          [](Kinematics& k, const py::handle& q) {
            ArmKinematics out;
            k.kinematics(as_vector6(q, "q"), out);
            return out;
          },
          py::arg("q"),
          "W, T, J_W and g(q) from q1..q6 in one forward pass (ArmKinematics): what a control tick computes.")
      .def(
          "dynamics",
          [](Kinematics& k, const py::handle& q, const py::handle& qd) {
            ArmDynamics out;
            k.dynamics(active_part(q, "q"), as_vector3(qd, "qd"), out);
            return out;
          },
          py::arg("q"), py::arg("qd"),
          "M, C qd + g, J_W and W in one pass (ArmDynamics): the simulated plant's step. q of length 3 or 6.")
      .def(
          "forward_dynamics",
          [](Kinematics& k, const py::handle& q, const py::handle& qd, const py::handle& tau,
             const py::handle& force) {
            const Eigen::Vector3d f = force.is_none() ? Eigen::Vector3d::Zero() : as_vector3(force, "O_force_at_W");
            return to_array(k.forward_dynamics(active_part(q, "q"), as_vector3(qd, "qd"), as_vector3(tau, "tau"), f));
          },
          py::arg("q"), py::arg("qd"), py::arg("tau"), py::arg("O_force_at_W") = py::none(),
          "Joint accelerations qdd (3,) from M qdd + C qd + g = tau + J_W^T O_force_at_W (base frame, N).")
      .def(
          "wrist_jacobians",
          [](Kinematics& k, const py::handle& q) {
            const DoubleArray a = as_double_array(q, "q");
            if (a.ndim() != 2 || (a.shape(1) != 3 && a.shape(1) != 6))
              throw py::value_error("q: expected shape (N, 3) or (N, 6), got " + shape_string(a));
            const py::ssize_t n = a.shape(0), cols = a.shape(1);
            py::array_t<double> out({n, py::ssize_t{3}, py::ssize_t{3}});
            double* data = out.mutable_data();
            const double* in = a.data();
            for (py::ssize_t i = 0; i < n; ++i) {
              const Eigen::Matrix3d J = k.wrist_jacobian(Eigen::Map<const Eigen::Vector3d>(in + i * cols));
              Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(data + 9 * i) = J;
            }
            return out;
          },
          py::arg("q"), "Batch: J_W for each row of q (N, 3) or (N, 6) -> (N, 3, 3).")
      .def(
          "wrist_positions",
          [](Kinematics& k, const py::object& q) {
            const DoubleArray a = as_double_array(q, "q");
            if (a.ndim() != 2 || (a.shape(1) != 3 && a.shape(1) != 6))
              throw py::value_error("q: expected shape (N, 3) or (N, 6), got " + shape_string(a));
            const py::ssize_t n = a.shape(0), cols = a.shape(1);
            MatrixX3dRowMajor out(n, 3);
            for (py::ssize_t i = 0; i < n; ++i)
              out.row(i) = k.wrist_position(Eigen::Map<const Eigen::Vector3d>(a.data() + i * cols)).transpose();
            return out;
          },
          py::arg("q"), "Batch: W for each row of q (N, 3) or (N, 6) -> (N, 3).")
      .def(
          "tip_positions",
          [](Kinematics& k, const py::object& q) {
            const Eigen::MatrixXd a = as_rows(q, "q", kNumJoints);
            MatrixX3dRowMajor out(a.rows(), 3);
            for (Eigen::Index i = 0; i < a.rows(); ++i) out.row(i) = k.tip_position(a.row(i).transpose()).transpose();
            return out;
          },
          py::arg("q"), "Batch: T for each row of q (N, 6) -> (N, 3).");
}

}  // namespace bindings
}  // namespace freewrist
