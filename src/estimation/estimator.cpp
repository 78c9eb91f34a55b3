#include "freewrist/estimation/estimator.hpp"

#include <cmath>
#include <limits>
#include <string>

#include <Eigen/SVD>

#include "freewrist/linalg.hpp"
#include "freewrist/config_error.hpp"

namespace freewrist {

namespace estimation_detail {

void require(bool ok, const char* owner, const char* field, const char* reason) {
  if (!ok) throw ConfigError(std::string(owner) + "." + field + ": " + reason);
}

bool positive_finite(double value) noexcept { return std::isfinite(value) && value > 0.0; }

}  // namespace estimation_detail

using estimation_detail::positive_finite;
using estimation_detail::require;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using estimation_detail::cofactors;

}  // namespace

const char* to_string(EstimatorStatus status) noexcept {
  switch (status) {
    case EstimatorStatus::kUpdated: return "UPDATED";
    case EstimatorStatus::kSkipped: return "SKIPPED";
    case EstimatorStatus::kRejected: return "REJECTED";
    case EstimatorStatus::kReverted: return "REVERTED";
    case EstimatorStatus::kPrimed: return "PRIMED";
  }
  return "UNKNOWN";
}

void EstimatorLimits::validate(const char* prefix) const {
  require(positive_finite(max_condition) && max_condition > 1.0, prefix, "max_condition", "must be finite and > 1");
  require(positive_finite(max_norm), prefix, "max_norm", "must be finite and > 0");
  require(positive_finite(max_step_m), prefix, "max_step_m", "must be finite and > 0");
}

double frobenius_condition_number(const Eigen::Matrix3d& J) noexcept {
  if (!J.allFinite()) return kInf;
  const Eigen::Matrix3d c = cofactors(J);
  const double det = J.row(0).dot(c.row(0));
  if (det == 0.0) return kInf;
  return J.norm() * c.norm() / std::abs(det);
}

Eigen::Matrix3d clamped_inverse(const Eigen::Matrix3d& J, double min_singular_value,
                                Eigen::Vector3d* singular_values_out) noexcept {
  if (singular_values_out) singular_values_out->setConstant(kNaN);
  if (!J.allFinite() || !positive_finite(min_singular_value)) return Eigen::Matrix3d::Zero();
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
// GCC 12 reports a false "maybe-uninitialized" inside Eigen 3.4's JacobiSVD.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
  const Eigen::JacobiSVD<Eigen::Matrix3d, Eigen::NoQRPreconditioner> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (singular_values_out) *singular_values_out = svd.singularValues();
  const Eigen::Vector3d inverse_values = svd.singularValues().cwiseMax(min_singular_value).cwiseInverse();
  Eigen::Matrix3d result = svd.matrixV() * inverse_values.asDiagonal() * svd.matrixU().transpose();
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
  return result;
}

// ------------------------------------------------------------------ JacobianEstimator

JacobianEstimator::JacobianEstimator(const char* owner, const Eigen::Matrix3d& J0, double r_eps,
                                     const EstimatorLimits& limits)
    : owner_(owner), J_(J0), J0_(J0), r_eps_(r_eps), limits_(limits) {
  limits_.validate((std::string(owner_) + ".limits").c_str());
  require(positive_finite(r_eps_), owner_, "r_eps", "must be finite and > 0 (metres per 10 ms sample)");
  require(r_eps_ < limits_.max_step_m, owner_, "r_eps", "must be below limits.max_step_m");
  validate_matrix(J0, "J0");
}

void JacobianEstimator::validate_matrix(const Eigen::Matrix3d& J0, const char* field) const {
  require(J0.allFinite(), owner_, field, "must be finite");
  require(J0.norm() <= limits_.max_norm, owner_, field, "||J0||_F exceeds limits.max_norm");
  if (!acceptable(J0)) {
    const double kappa = frobenius_condition_number(J0);
    const std::string reason = std::string("singular or ill-conditioned (Frobenius condition number ") +
                               std::to_string(kappa) + " > limits.max_condition " +
                               std::to_string(limits_.max_condition) + ")";
    require(false, owner_, field, reason.c_str());
  }
}

void JacobianEstimator::reset() noexcept {
  J_ = J0_;
  innovation_.setZero();
  has_innovation_ = false;
  counts_ = EstimatorHealth{};
  sample_W_.setZero();
  sample_T_.setZero();
  has_sample_ = false;
  reset_state();
}

void JacobianEstimator::reset(const Eigen::Matrix3d& J0) {
  validate_matrix(J0, "J0");
  validate_J0(J0);
  J0_ = J0;
  reset();
}

Eigen::Matrix3d JacobianEstimator::safe_inverse(double min_singular_value) const noexcept {
  return clamped_inverse(J_, min_singular_value);
}

EstimatorHealth JacobianEstimator::health() const noexcept {
  EstimatorHealth h = counts_;
  h.condition_number = linalg::condition_number(J_);
  h.last_innovation_m = has_innovation_ ? innovation_.norm() : kNaN;
  return h;
}

EstimatorStatus JacobianEstimator::update_absolute(const Eigen::Vector3d& I_W, const Eigen::Vector3d& I_T) noexcept {
  if (!I_W.allFinite() || !I_T.allFinite()) return finish(EstimatorStatus::kRejected);
  if (!has_sample_) {
    sample_W_ = I_W;
    sample_T_ = I_T;
    has_sample_ = true;
    return finish(EstimatorStatus::kPrimed);
  }
  const Eigen::Vector3d dW = I_W - sample_W_;
  const Eigen::Vector3d dT = I_T - sample_T_;
  sample_W_ = I_W;
  sample_T_ = I_T;
  return update(dW, dT);
}

}  // namespace freewrist
