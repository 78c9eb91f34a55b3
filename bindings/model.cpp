#include "common.hpp"

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace bindings {
namespace {

using RowVector6 = Eigen::Matrix<double, 1, 6>;


// Per-joint arrays in the Python API are (6,) vectors over one member of JointLimits.
template <double JointLimits::*Member>
void bind_limit(py::class_<ApolloModel>& cls, const char* name, const char* doc) {
  cls.def_property(
      name,
      [](const ApolloModel& m) {
        Eigen::VectorXd v(kNumJoints);
        for (int i = 0; i < kNumJoints; ++i) v(i) = m.joint_limits[i].*Member;
        return v;
      },
      [name](ApolloModel& m, const py::object& value) {
        const Vector6d v = as_vector6(value, name);
        for (int i = 0; i < kNumJoints; ++i) m.joint_limits[i].*Member = v(i);
      },
      doc);
}

}  // namespace

void bind_model(py::module_& m) {
  m.attr("NUM_ACTIVE_JOINTS") = kNumActiveJoints;
  m.attr("NUM_PASSIVE_JOINTS") = kNumPassiveJoints;
  m.attr("NUM_JOINTS") = kNumJoints;

  py::class_<ApolloModel> cls(m, "ApolloModel", R"doc(
The Apollo robot's description: modified-DH table, probe tip offset, link
masses and inertias, joint limits, encoder resolutions, gravity.

ApolloModel() is the default prototype (DESIGN.md section 2, docs/model.md).
Keyword arguments override fields, e.g. ApolloModel(wrist_payload_mass=0.8);
the result is validated and a bad value raises ConfigError naming the field.
Units: metres, radians, kilograms, seconds; vectors in the robot base frame.
)doc");
  cls.def(py::init([](const py::kwargs& overrides) {
            py::object model = py::cast(ApolloModel());
            for (const auto& item : overrides) {
              const std::string key = py::str(item.first);
              if (key.empty() || key[0] == '_' || !py::hasattr(model, key.c_str()) ||
                  py::isinstance<py::function>(model.attr(key.c_str())) || key == "probe_length")
                throw py::type_error("ApolloModel: unknown field '" + key + "'");
              model.attr(key.c_str()) = item.second;
            }
            ApolloModel result = model.cast<ApolloModel>();
            result.validate();
            return result;
          }))
      .def("validate", &ApolloModel::validate, "Raise ConfigError naming the first invalid field.")
      .def_property(
          "dh",
          [](const ApolloModel& mdl) {
            Eigen::Matrix<double, 6, 4, Eigen::RowMajor> t;
            for (int i = 0; i < kNumJoints; ++i)
              t.row(i) << mdl.dh[i].alpha_prev_rad, mdl.dh[i].a_prev_m, mdl.dh[i].d_m, mdl.dh[i].theta_offset_rad;
            return t;
          },
          [](ApolloModel& mdl, const py::object& value) {
            const Eigen::MatrixXd t = as_rows(value, "dh", 4);
            if (t.rows() != kNumJoints) throw py::value_error("dh: expected shape (6, 4)");
            for (int i = 0; i < kNumJoints; ++i) mdl.dh[i] = {t(i, 0), t(i, 1), t(i, 2), t(i, 3)};
          },
          "Modified-DH table, one row per joint: (alpha_{i-1}, a_{i-1}, d_i, theta_offset_i).")
      .def_property(
          "probe_tip_in_frame6", [](const ApolloModel& mdl) { return mdl.probe_tip_in_frame6_m; },
          [](ApolloModel& mdl, const py::object& v) {
            mdl.probe_tip_in_frame6_m = as_vector3(v, "probe_tip_in_frame6");
          },
          "Tip T in frame 6, metres (default (0, 0, 0.25)).")
      .def_property_readonly("probe_length", &ApolloModel::probe_length_m, "Distance W -> T, metres.")
      .def_property(
          "link_masses",
          [](const ApolloModel& mdl) {
            return Eigen::Vector3d(mdl.links[0].mass_kg, mdl.links[1].mass_kg, mdl.links[2].mass_kg);
          },
          [](ApolloModel& mdl, const py::object& v) {
            const Eigen::Vector3d masses = as_vector3(v, "link_masses");
            for (int i = 0; i < 3; ++i) mdl.links[i].mass_kg = masses(i);
          },
          "Masses of links 1..3, kg.")
      .def_property(
          "link_centers_of_mass",
          [](const ApolloModel& mdl) {
            Eigen::Matrix<double, 3, 3, Eigen::RowMajor> c;
            for (int i = 0; i < 3; ++i) c.row(i) = mdl.links[i].center_of_mass_m.transpose();
            return c;
          },
          [](ApolloModel& mdl, const py::object& v) {
            const Eigen::Matrix3d c = as_matrix3(v, "link_centers_of_mass");
            for (int i = 0; i < 3; ++i) mdl.links[i].center_of_mass_m = c.row(i).transpose();
          },
          "Row i: centre of mass of link i+1 in its own frame, m.")
      .def_property(
          "link_inertias",
          [](const ApolloModel& mdl) {
            py::array_t<double> out({3, 3, 3});
            auto r = out.mutable_unchecked<3>();
            for (int i = 0; i < 3; ++i)
              for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b) r(i, a, b) = mdl.links[i].inertia_about_com_kg_m2(a, b);
            return out;
          },
          [](ApolloModel& mdl, const py::object& v) {
            const DoubleArray a = as_double_array(v, "link_inertias");
            if (a.ndim() != 3 || a.shape(0) != 3 || a.shape(1) != 3 || a.shape(2) != 3)
              throw py::value_error("link_inertias: expected shape (3, 3, 3), got " + shape_string(a));
            for (int i = 0; i < 3; ++i)
              for (int r = 0; r < 3; ++r)
                for (int c = 0; c < 3; ++c) mdl.links[i].inertia_about_com_kg_m2(r, c) = a.at(i, r, c);
          },
          "link_inertias[i]: inertia of link i+1 about its centre of mass, in its frame, kg m^2.")
      .def_property(
          "wrist_payload_mass", [](const ApolloModel& mdl) { return mdl.wrist_payload_mass_kg; },
          [](ApolloModel& mdl, double v) { mdl.wrist_payload_mass_kg = v; },
          "Passive wrist + probe, lumped at W, kg.")
      .def_property(
          "encoder_counts_per_rev",
          [](const ApolloModel& mdl) { return Eigen::Map<const Vector6d>(mdl.encoder_counts_per_rev.data()); },
          [](ApolloModel& mdl, const py::object& v) {
            const Vector6d c = as_vector6(v, "encoder_counts_per_rev");
            for (int i = 0; i < kNumJoints; ++i) mdl.encoder_counts_per_rev[i] = c(i);
          },
          "Counts per joint revolution, joints 1..6.")
      .def("encoder_resolution", &ApolloModel::encoder_resolution_rad, py::arg("joint_index"),
           "Encoder resolution of joint joint_index (0-based), rad.")
      .def_property(
          "gravity", [](const ApolloModel& mdl) { return mdl.gravity_in_base_m_s2; },
          [](ApolloModel& mdl, const py::object& v) { mdl.gravity_in_base_m_s2 = as_vector3(v, "gravity"); },
          "Gravity in the base frame, m/s^2.");
  bind_limit<&JointLimits::position_min_rad>(cls, "joint_position_min", "Lower position limits, rad (6,).");
  bind_limit<&JointLimits::position_max_rad>(cls, "joint_position_max", "Upper position limits, rad (6,).");
  bind_limit<&JointLimits::velocity_max_rad_s>(cls, "joint_velocity_max", "Velocity limits, rad/s (6,).");
  bind_limit<&JointLimits::torque_max_nm>(cls, "joint_torque_max",
                                          "Motor torque limits, N m (6,); 0 for the passive joints.");
  cls.def("__repr__", [](const ApolloModel& mdl) {
    return "ApolloModel(probe_length=" + std::to_string(mdl.probe_length_m()) +
           " m, wrist_payload_mass=" + std::to_string(mdl.wrist_payload_mass_kg) + " kg)";
  });

  m.def("nominal_active_joints", &NominalPose::active_joints_rad,
        "q1..q3 of the documented nominal working pose (docs/model.md), rad.");
  m.def("nominal_joints", &NominalPose::joints_rad,
        "q1..q6 of the nominal pose: the probe along +x of the base, rad.");
  m.def("nominal_probe_axis", &NominalPose::probe_axis_in_base, "Unit probe axis at the nominal pose (base frame).");
  m.attr("WRIST_TO_ORIFICE") = NominalPose::kWristToOrificeM;
}

}  // namespace bindings
}  // namespace freewrist
