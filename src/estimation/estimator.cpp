#include "freewrist/estimation/estimator.hpp"

#include <cmath>
#include <limits>
#include <string>

#include <Eigen/SVD>

#include "freewrist/linalg.hpp"
#include "freewrist/model/apollo_model.hpp"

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

// Cofactor matrix: C(i, j) = (-1)^(i+j) minor(i, j); J^-1 = C^T / det(J).
inline Eigen::Matrix3d cofactors(const Eigen::Matrix3d& a) noexcept {
  Eigen::Matrix3d c;
  c(0, 0) = a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1);
  c(0, 1) = a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2);
  c(0, 2) = a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0);
  c(1, 0) = a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2);
  c(1, 1) = a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0);
  c(1, 2) = a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1);
  c(2, 0) = a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1);
  c(2, 1) = a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2);
  c(2, 2) = a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0);
  return c;
}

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

Eigen::Matrix3d clamped_inverse(const Eigen::Matrix3d& J, double min_singular_value) noexcept {
  if (!J.allFinite() || !positive_finite(min_singular_value)) return Eigen::Matrix3d::Zero();
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
// GCC 12 reports a false "maybe-uninitialized" inside Eigen 3.4's JacobiSVD.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
  const Eigen::JacobiSVD<Eigen::Matrix3d, Eigen::NoQRPreconditioner> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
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
    : owner_(owner), J_(J0), J0_(J0), r_eps_(r_eps), limits_(limits), last_innovation_norm_(kNaN) {
  limits_.validate((std::string(owner_) + ".limits").c_str());
  require(positive_finite(r_eps_), owner_, "r_eps", "must be finite and > 0 (metres per 10 ms sample)");
  require(r_eps_ < limits_.max_step_m, owner_, "r_eps", "must be below limits.max_step_m");
  validate_matrix(J0, "J0");
}

void JacobianEstimator::validate_matrix(const Eigen::Matrix3d& J0, const char* field) const {
  require(J0.allFinite(), owner_, field, "must be finite");
  require(J0.norm() <= limits_.max_norm, owner_, field, "||J0||_F exceeds limits.max_norm");
  const double kappa = frobenius_condition_number(J0);
  if (!(kappa <= limits_.max_condition)) {
    const std::string reason = std::string("singular or ill-conditioned (Frobenius condition number ") +
                               std::to_string(kappa) + " > limits.max_condition " +
                               std::to_string(limits_.max_condition) + ")";
    require(false, owner_, field, reason.c_str());
  }
}

void JacobianEstimator::reset() noexcept {
  J_ = J0_;
  innovation_.setZero();
  last_innovation_norm_ = kNaN;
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
  h.last_innovation_m = last_innovation_norm_;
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

std::optional<EstimatorStatus> JacobianEstimator::screen(const Eigen::Vector3d& dW, const Eigen::Vector3d& dT) noexcept {
  if (!dW.allFinite() || !dT.allFinite()) return finish(EstimatorStatus::kRejected);
  const double max_step_sq = limits_.max_step_m * limits_.max_step_m;
  // A squared norm of 1e300 overflows to +inf, which is > max_step_sq: rejected.
  if (!(dW.squaredNorm() <= max_step_sq) || !(dT.squaredNorm() <= max_step_sq))
    return finish(EstimatorStatus::kRejected);
  innovation_ = dT - J_ * dW;
  last_innovation_norm_ = innovation_.norm();
  if (dW.norm() < r_eps_) return finish(EstimatorStatus::kSkipped);
  return std::nullopt;
}

bool JacobianEstimator::acceptable(const Eigen::Matrix3d& candidate) const noexcept {
  if (!candidate.allFinite()) return false;
  const double norm = candidate.norm();
  if (!(norm <= limits_.max_norm)) return false;
  const Eigen::Matrix3d c = cofactors(candidate);
  const double det = candidate.row(0).dot(c.row(0));
  // kappa_F = ||J||_F ||C||_F / |det| <= max_condition, without dividing
  // (det != 0 first: a rank-1 or zero J has C = 0 and would pass 0 <= 0).
  const double abs_det = std::abs(det);
  return abs_det > 0.0 && norm * c.norm() <= limits_.max_condition * abs_det;
}

EstimatorStatus JacobianEstimator::commit(const Eigen::Matrix3d& candidate) noexcept {
  if (!acceptable(candidate)) return finish(EstimatorStatus::kReverted);
  J_ = candidate;
  return finish(EstimatorStatus::kUpdated);
}

EstimatorStatus JacobianEstimator::finish(EstimatorStatus status) noexcept {
  switch (status) {
    case EstimatorStatus::kUpdated: ++counts_.updates_applied; break;
    case EstimatorStatus::kSkipped: ++counts_.skipped; break;
    case EstimatorStatus::kRejected: ++counts_.rejected; break;
    case EstimatorStatus::kReverted: ++counts_.reverted; break;
    case EstimatorStatus::kPrimed: ++counts_.primed; break;
  }
  counts_.last_status = status;
  return status;
}

}  // namespace freewrist
