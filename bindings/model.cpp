#include "common.hpp"

#include <sstream>

#include "freewrist/model/apollo_model.hpp"
#include "freewrist/model/urdf.hpp"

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

  py::class_<LinkInertia> inertia(m, "LinkInertia", R"doc(
Mass properties of one rigid body in its own frame: mass_kg, center_of_mass_m
(3,) and inertia_about_com_kg_m2 (3, 3) about the centre of mass.
ApolloModel.probe and ApolloModel.wrist_links[i] are views into the model:
setting their fields changes the model.)doc");
  inertia
      .def(py::init([](double mass, const py::object& com, const py::object& I) {
             LinkInertia link;
             link.mass_kg = mass;
             link.center_of_mass_m = as_vector3(com, "center_of_mass_m");
             link.inertia_about_com_kg_m2 = as_matrix3(I, "inertia_about_com_kg_m2");
             return link;
           }),
           py::arg("mass_kg") = 0.0, py::arg("center_of_mass_m") = Eigen::Vector3d::Zero().eval(),
           py::arg("inertia_about_com_kg_m2") = Eigen::Matrix3d::Zero().eval())
      .def_readwrite("mass_kg", &LinkInertia::mass_kg, "kg");
  vector3_property(inertia, "center_of_mass_m", &LinkInertia::center_of_mass_m, "In the body's frame, m.");
  inertia.def_property(
      "inertia_about_com_kg_m2", [](const LinkInertia& l) { return Eigen::Matrix3d(l.inertia_about_com_kg_m2); },
      [](LinkInertia& l, const py::object& v) { l.inertia_about_com_kg_m2 = as_matrix3(v, "inertia_about_com_kg_m2"); },
      "About the centre of mass, in the body's frame, kg m^2.");
  inertia.def("__repr__", [](const LinkInertia& l) {
    std::ostringstream os;
    os << "LinkInertia(mass_kg=" << l.mass_kg << ", center_of_mass_m=[" << l.center_of_mass_m.x() << ", "
       << l.center_of_mass_m.y() << ", " << l.center_of_mass_m.z() << "])";
    return os.str();
  });

  py::class_<ApolloModel> cls(m, "ApolloModel", R"doc(
The Apollo robot's description: modified-DH table, probe tip offset, link
masses and inertias, joint limits, encoder resolutions, gravity.

ApolloModel() is the default prototype (docs/model.md).
Keyword arguments override fields, e.g. ApolloModel(probe=LinkInertia(0.3, [0, 0, 0.1], I));
the result is validated and a bad value raises ConfigError naming the field.
Units: metres, radians, kilograms, seconds; vectors in the robot base frame.
)doc");
  cls.def(py::init([](const py::kwargs& overrides) {
            py::object model = py::cast(ApolloModel());
            for (const auto& item : overrides) {
              const std::string key = py::str(item.first);
              if (key.empty() || key[0] == '_' || !py::hasattr(model, key.c_str()) ||
                  py::isinstance<py::function>(model.attr(key.c_str())) || key == "probe_length" ||
                  key == "passive_mass_kg" || key == "probe_center_of_mass_distance_m")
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
      .def_readwrite("probe", &ApolloModel::probe,
                     "The probe (LinkInertia in frame 6; its centre of mass on the axis W -> T). A view: "
                     "model.probe.mass_kg = 0.3 changes the model.")
      .def_property(
          "wrist_links",
          [](py::object self) {
            ApolloModel& mdl = self.cast<ApolloModel&>();
            py::tuple links(kNumPassiveJoints);
            for (int i = 0; i < kNumPassiveJoints; ++i)
              links[i] = py::cast(&mdl.wrist_links[static_cast<std::size_t>(i)],
                                  py::return_value_policy::reference_internal, self);
            return links;
          },
          [](ApolloModel& mdl, const py::sequence& links) {
            if (links.size() != kNumPassiveJoints)
              throw py::value_error("wrist_links: expected 3 LinkInertia, got " + std::to_string(links.size()));
            for (int i = 0; i < kNumPassiveJoints; ++i)
              mdl.wrist_links[static_cast<std::size_t>(i)] = links[static_cast<std::size_t>(i)].cast<LinkInertia>();
          },
          "Links 4..6 of the passive wrist (a tuple of LinkInertia views, each in its frame; centres of mass at W).")
      .def_property_readonly("passive_mass_kg", &ApolloModel::passive_mass_kg,
                             "Links 4-6 and the probe: the arm's point mass at W, kg.")
      .def_property_readonly("probe_center_of_mass_distance_m", &ApolloModel::probe_center_of_mass_distance_m,
                             "Distance from W of the probe's centre of mass along the probe, m.")
      .def(
          "to_urdf",
          [](const ApolloModel& mdl, const std::string& robot_name, const std::string& hardware_plugin,
             bool ros2_control, bool visuals) {
            UrdfOptions options;
            options.robot_name = robot_name;
            options.hardware_plugin = hardware_plugin;
            options.ros2_control = ros2_control;
            options.visuals = visuals;
            return to_urdf(mdl, options);
          },
          py::arg("robot_name") = "apollo", py::arg("hardware_plugin") = "mock_components/GenericSystem",
          py::arg("ros2_control") = true, py::arg("visuals") = true,
          R"doc(The model as a URDF document (str): links base_link, link1..link6 (DH frames),
wrist_centre (W), probe, probe_tip (T); joints joint1..joint6 with limits and
every body's inertial; a <ros2_control> block (joints 1-3: effort command,
position/velocity/effort state; 4-6: position/velocity state). docs/model.md.)doc")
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
           " m, passive_mass_kg=" + std::to_string(mdl.passive_mass_kg()) + ")";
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
