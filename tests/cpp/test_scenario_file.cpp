// Scenario files in C++: every built-in loads with its frame where the
// nominal pose says, bad files are rejected naming the file, the field and the
// reason (every case; Python checks one of each kind), and the built
// environment behaves as the file says.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/sim/scenario_file.hpp"

#ifndef FREEWRIST_SOURCE_DIR
#error "the test needs FREEWRIST_SOURCE_DIR (tests/cpp/CMakeLists.txt)"
#endif

namespace freewrist {
namespace {

const std::string kDataDir = std::string(FREEWRIST_SOURCE_DIR) + "/python/freewrist/scenarios/data";

// The small valid scenario both test suites edit into bad ones.
const std::string& good_text() {
  static const std::string text = [] {
    const std::string path = std::string(FREEWRIST_SOURCE_DIR) + "/tests/data/scenario_good.toml";
    std::ifstream in(path);
    if (!in) throw std::runtime_error("cannot read " + path);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }();
  return text;
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(ScenarioFile, EveryBuiltInLoadsWithItsFrameAtTheNominalPose) {
  const std::vector<std::string> names = scenario_names(kDataDir);
  ASSERT_EQ(names, (std::vector<std::string>{"foam_phantom", "free_space", "rectum", "targeting_phantom", "trocar",
                                             "vagina"}));
  for (const std::string& name : names) {
    const LoadedScenario s = load_scenario_file(resolve_scenario_file(name, {kDataDir}));
    EXPECT_EQ(s.spec.scenario.name, name);
    const double depth = name == "targeting_phantom" ? 0.11 : NominalPose::kWristToOrificeM;
    EXPECT_LT((s.frame.origin - (s.nominal_wrist + depth * s.nominal_axis)).norm(), 1e-15) << name;
    Eigen::Matrix3d R_OP;
    R_OP << 0, 1, 0, -1, 0, 0, 0, 0, 1;
    EXPECT_LT((s.frame.R_OP - R_OP).cwiseAbs().maxCoeff(), 1e-15) << name;
    EXPECT_DOUBLE_EQ(s.probe_length_m, ApolloModel{}.probe_length_m());
    if (name == "free_space") {
      EXPECT_EQ(s.tissue, nullptr);
      EXPECT_NE(dynamic_cast<FreeSpaceEnvironment*>(s.environment.get()), nullptr);
    } else {
      ASSERT_NE(s.tissue, nullptr);
      TissueEquilibrium eq;
      EXPECT_EQ(s.tissue->equilibrium(s.nominal_wrist, s.nominal_axis, eq), EnvironmentStatus::kOk) << name;
    }
  }
}

TEST(ScenarioFile, VaginaElementsAreNamedPlacedAndAnisotropic) {
  const LoadedScenario s = load_scenario_file(kDataDir + "/vagina.toml");
  ASSERT_EQ(s.elements.size(), 4u);
  EXPECT_EQ(s.elements[0].first, "introitus");
  EXPECT_EQ(s.elements[1].first, "mid_canal");
  EXPECT_EQ(s.elements[2].first, "cervix");
  EXPECT_EQ(s.elements[3].first, "probe_weight");
  const auto& ring = dynamic_cast<const RingElement&>(*s.elements[0].second);
  EXPECT_LT((ring.anchor().rest_point() - s.frame.origin).norm(), 1e-15);
  const Eigen::Matrix3d K_P = s.frame.R_OP.transpose() * ring.config().law.stiffness_n_m * s.frame.R_OP;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(K_P);
  EXPECT_NEAR(eig.eigenvalues()(0), 0.0, 1e-9);
  EXPECT_NEAR(eig.eigenvalues()(1), 300.0, 1e-9);
  EXPECT_NEAR(eig.eigenvalues()(2), 900.0, 1e-9);
  const auto& cervix = dynamic_cast<const PointContactElement&>(*s.elements[2].second);
  EXPECT_TRUE(cervix.config().at_tip);
  EXPECT_DOUBLE_EQ(cervix.config().law.barrier_radius_m, 0.01);
  EXPECT_LT((cervix.config().law.barrier_axis - s.nominal_axis).norm(), 1e-15);
  ASSERT_TRUE(s.spec.friction.has_value());
  EXPECT_DOUBLE_EQ(s.spec.friction->coulomb_n, 0.3);
  ASSERT_TRUE(s.spec.workspace.has_value());
  EXPECT_DOUBLE_EQ(s.spec.workspace->tip_mobility_radius_m, 0.01);
}

// One mass model: the tissue's probe weight is the robot model's probe, whatever it is.
TEST(ScenarioFile, ProbeWeightIsTheRobotModelsProbe) {
  ApolloModel robot;
  robot.probe.mass_kg = 0.4;
  robot.probe.center_of_mass_m = Eigen::Vector3d(0.0, 0.0, 0.11);
  robot.gravity_in_base_m_s2 = Eigen::Vector3d(0.2, 0.0, -9.8);
  const LoadedScenario s = load_scenario_file(kDataDir + "/vagina.toml", robot);
  ASSERT_EQ(s.elements[3].first, "probe_weight");
  const auto& weight = dynamic_cast<const ProbeWeightElement&>(*s.elements[3].second);
  EXPECT_EQ(weight.config().mass_kg, 0.4);
  EXPECT_DOUBLE_EQ(weight.config().com_distance_m, 0.11);
  EXPECT_EQ(weight.config().gravity_m_s2, robot.gravity_in_base_m_s2);
  // weight_on_tissue = "none": no element.
  const std::string none = ::testing::TempDir() + "/probe_none.toml";
  {
    std::ifstream in(kDataDir + "/vagina.toml");
    std::stringstream text;
    text << in.rdbuf();
    std::string t = text.str();
    t.replace(t.find("weight_on_tissue = \"moment\""), 27, "weight_on_tissue = \"none\"");
    std::ofstream(none) << t;
  }
  EXPECT_EQ(load_scenario_file(none, robot).elements.size(), 3u);
}

TEST(ScenarioFile, TrocarIsTheExactLeverArmForALongerProbe) {
  ApolloModel robot;
  robot.probe_tip_in_frame6_m = Eigen::Vector3d(0.0, 0.0, 0.3);
  const LoadedScenario s = load_scenario_file(kDataDir + "/trocar.toml", robot);
  EXPECT_DOUBLE_EQ(s.probe_length_m, 0.3);
  ASSERT_NE(s.tissue, nullptr);
  EXPECT_TRUE(s.tissue->has_trocar());
  const Eigen::Matrix3d O_J = interaction_matrix_fd(*s.environment, 0.0, s.nominal_wrist, s.nominal_axis, 0.3);
  const Eigen::Matrix3d I_J = s.frame.R_OP.transpose() * O_J * s.frame.R_OP;
  EXPECT_LT((I_J - Eigen::Vector3d(-0.5, 1.0, -0.5).asDiagonal().toDenseMatrix()).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(ScenarioFile, DefaultsAreFilledIn) {
  const ScenarioSpec s = parse_scenario(good_text(), "good");
  EXPECT_EQ(s.scenario.model, "tissue");
  EXPECT_FALSE(s.frame.has_value());
  EXPECT_FALSE(s.solver.has_value());
  ASSERT_EQ(s.rings.size(), 1u);
  EXPECT_DOUBLE_EQ(s.rings[0].end_fade_m, 0.005);
  EXPECT_DOUBLE_EQ(s.rings[0].breathing_gain, 1.0);
  EXPECT_TRUE(s.rings[0].stiffness_diagonal);
  EXPECT_FALSE(s.rings[0].creep.has_value());
  ASSERT_EQ(s.point_contacts.size(), 1u);
  EXPECT_EQ(s.point_contacts[0].barrier, "lateral");
  EXPECT_FALSE(s.point_contacts[0].arc_length_m.has_value());
  const std::string with_solver = good_text() + "\n[solver]\nmax_iterations = 20\n";
  const ScenarioSpec t = parse_scenario(with_solver, "good");
  ASSERT_TRUE(t.solver.has_value());
  EXPECT_EQ(t.solver->max_iterations, 20);
  EXPECT_DOUBLE_EQ(t.solver->tolerance_nm, 1e-10);
}

struct BadCase {
  std::string text, field, reason;
};

class ScenarioFileErrors : public ::testing::TestWithParam<int> {};

std::vector<BadCase> bad_cases() {
  const std::string g = good_text();
  return {
      {replaced(g, "description = \"a test canal\"\n", ""), "scenario.description", "missing (required)"},
      {replaced(g, "stiffness_n_m = [500.0, 0.0, 300.0]\n", ""), "ring[0].stiffness_n_m", "missing"},
      {replaced(g, "name = \"cervix\"\n", ""), "point_contact[0].name", "missing"},
      {replaced(g, "[scenario]", "[scenari]"), "scenari", "unknown key (allowed here: scenario, frame,"},
      {replaced(g, "[500.0, 0.0, 300.0]", "[500.0, 0.0, -300.0]"), "ring[0].stiffness_n_m[2]", "must be >= 0 (got -300)"},
      {replaced(g, "barrier_stiffness_n_m = 2e4", "barrier_stiffness_n_m = -1.0"),
       "point_contact[0].barrier_stiffness_n_m", ">= 0"},
      {replaced(g, "barrier_stiffness_n_m = 2e4", "barrier_stiffness_n_m = 0.0"),
       "point_contact[0].barrier_stiffness_n_m", "> 0 when barrier_radius_m > 0"},
      {replaced(g, "position_m = [0.0, 0.0, 0.0]", "position_m = [0.0, 0.0]"), "ring[0].position_m",
       "must be a list of 3 numbers (got [0.0, 0.0])"},
      {replaced(g, "[500.0, 0.0, 300.0]", "\"stiff\""), "ring[0].stiffness_n_m",
       "must be [k_x, k_y, k_z] or a 3x3 list of lists, N/m (got 'stiff')"},
      {replaced(g, "[500.0, 0.0, 300.0]", "[[500.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 300.0]]"),
       "ring[0].stiffness_n_m", "symmetric"},
      {replaced(g, "[500.0, 0.0, 300.0]", "[[500.0, 600.0, 0.0], [600.0, 10.0, 0.0], [0.0, 0.0, 300.0]]"), "ring[0]",
       "positive semi-definite"},
      {g + "\n[ring.creep]\ntime_constant_s = 30.0\nfraction = 1.5\n", "ring[0].creep.fraction", "must be <= 1 (got 1.5)"},
      {replaced(g, "name = \"cervix\"", "name = \"introitus\""), "point_contact[0].name", "duplicate element name 'introitus'"},
      {g + "\n[probe]\nmass_kg = 0.25\n", "probe.mass_kg", "the probe's mass properties are the robot model's"},
      {g + "\n[probe]\ncom_from_wrist_m = 0.1\n", "probe.com_from_wrist_m", "ApolloModel.probe"},
      {g + "\n[probe]\nweight_on_tissue = \"all\"\n", "probe.weight_on_tissue",
       "must be one of 'moment', 'none' (got 'all')"},
      {g + "\n[probe]\nweight_on_tissue = true\n", "probe.weight_on_tissue", "must be a string"},
      {g + "\n[probe]\nweight = 0.25\n", "probe.weight", "unknown key"},
      {g + "\n[solver]\nmax_iterations = 2.5\n", "solver.max_iterations", "must be an integer (got 2.5)"},
      {g + "\n[solver]\nmax_step_rad = inf\n", "solver.max_step_rad", "must be finite"},
      {replaced(g, "description = \"a test canal\"", "description = \"x\"\nmodel = \"jelly\""), "scenario.model",
       "must be one of 'tissue', 'free_space' (got 'jelly')"},
      {replaced(g, "barrier_radius_m = 0.01", "barier_radius_m = 0.01"), "point_contact[0].barier_radius_m",
       "unknown key"},
      {g + "\n[friction]\ncoulomb_n = 1.0\nviscous = 2.0\n", "friction.viscous", "unknown key"},
      {replaced(g, "[[ring]]", "[[rings]]"), "rings", "unknown key"},
      {replaced(g, "description = \"a test canal\"", "description = \"x\"\nmodel = \"free_space\""), "ring",
       "not allowed when scenario.model = 'free_space'"},
      {g.substr(0, g.find("[[ring]]")), "ring", "at least one ring"},
      {replaced(g, "[[ring]]", "[[ring]"), "(syntax)", ""},
      {"scenario = 5\n", "scenario", "must be a table (got 5)"},
      {g + "\n[frame]\nwrist_to_origin_m = 0.0\n", "frame.wrist_to_origin_m", "must be > 0 (got 0)"},
  };
}

TEST_P(ScenarioFileErrors, NameTheFileTheFieldAndTheReason) {
  const BadCase c = bad_cases()[static_cast<std::size_t>(GetParam())];
  try {
    load_scenario_text(c.text, "bad.toml");
    FAIL() << "accepted: expected " << c.field << ": " << c.reason;
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), "bad.toml");
    EXPECT_EQ(e.field(), c.field) << e.what();
    EXPECT_NE(e.reason().find(c.reason), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()), "bad.toml: " + e.field() + ": " + e.reason());
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, ScenarioFileErrors, ::testing::Range(0, static_cast<int>(bad_cases().size())));

TEST(ScenarioFile, UnknownNamesAndMissingFiles) {
  try {
    resolve_scenario_file("uterus", {kDataDir});
    FAIL();
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.field(), "(file)");
    EXPECT_NE(e.reason().find("no built-in scenario 'uterus' (available: foam_phantom, free_space"), std::string::npos)
        << e.what();
  }
  try {
    load_scenario_file("/nonexistent/scenario.toml");
    FAIL();
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), "/nonexistent/scenario.toml");
    EXPECT_EQ(e.reason(), "not found");
  }
  EXPECT_THROW(resolve_scenario_file("/nonexistent/scenario.toml", {kDataDir}), ScenarioError);
  EXPECT_EQ(resolve_scenario_file("vagina", {"/nonexistent", kDataDir}), kDataDir + "/vagina.toml");
}

}  // namespace
}  // namespace freewrist
