#include "freewrist/sim/hand_guide.hpp"

#include <cmath>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

void HandGrip::validate() const {
  const auto check = [](double v, const char* field) {
    if (!std::isfinite(v) || v < 0.0) throw ConfigError(std::string("HandGrip.") + field + ": must be finite and >= 0");
  };
  check(stiffness_n_m, "stiffness_n_m");
  check(damping_n_s_m, "damping_n_s_m");
  check(max_force_n, "max_force_n");
}

HandGuidedEnvironment::HandGuidedEnvironment(std::shared_ptr<WristEnvironment> inner, const PathRows& path_W,
                                             double path_start_s, double path_period_s, const HandGrip& grip)
    : inner_(std::move(inner)), path_(path_W), start_s_(path_start_s), period_s_(path_period_s), grip_(grip) {
  if (!inner_) throw ConfigError("HandGuidedEnvironment.inner: must not be null");
  if (path_.rows() == 0) throw ConfigError("HandGuidedEnvironment.path: must have at least one row");
  if (!path_.allFinite()) throw ConfigError("HandGuidedEnvironment.path: must be finite");
  if (!std::isfinite(start_s_)) throw ConfigError("HandGuidedEnvironment.path_start_s: must be finite");
  if (!(std::isfinite(period_s_) && period_s_ > 0.0))
    throw ConfigError("HandGuidedEnvironment.path_period_s: must be finite and > 0");
  grip_.validate();
}

double HandGuidedEnvironment::path_end_s() const noexcept {
  return start_s_ + period_s_ * static_cast<double>(path_.rows() - 1);
}

void HandGuidedEnvironment::reset() noexcept {
  inner_->reset();
  has_previous_ = false;
  last_hand_force_.setZero();
}

Eigen::Vector3d HandGuidedEnvironment::hand_target(double t_s) const noexcept {
  const double s = (t_s - start_s_) / period_s_;
  const Eigen::Index last = path_.rows() - 1;
  if (!(s > 0.0)) return path_.row(0).transpose();
  if (s >= static_cast<double>(last)) return path_.row(last).transpose();
  const Eigen::Index i = static_cast<Eigen::Index>(std::floor(s));
  const double f = s - static_cast<double>(i);
  return ((1.0 - f) * path_.row(i) + f * path_.row(i + 1)).transpose();
}

Eigen::Vector3d HandGuidedEnvironment::hand_target_velocity(double t_s) const noexcept {
  const double s = (t_s - start_s_) / period_s_;
  const Eigen::Index last = path_.rows() - 1;
  if (!(s >= 0.0) || s >= static_cast<double>(last) || last == 0) return Eigen::Vector3d::Zero();
  const Eigen::Index i = static_cast<Eigen::Index>(std::floor(s));
  return ((path_.row(i + 1) - path_.row(i)) / period_s_).transpose();
}

EnvironmentStatus HandGuidedEnvironment::evaluate(double t_s, const Eigen::Vector3d& O_W,
                                                  const Eigen::Vector3d& O_axis_previous,
                                                  EnvironmentSample& out) noexcept {
  const EnvironmentStatus status = inner_->evaluate(t_s, O_W, O_axis_previous, out);
  if (!O_W.allFinite() || !std::isfinite(t_s)) return EnvironmentStatus::kInvalidInput;
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();
  if (has_previous_ && t_s > t_previous_) v_W = (O_W - W_previous_) / (t_s - t_previous_);
  W_previous_ = O_W;
  t_previous_ = t_s;
  has_previous_ = true;
  if (grip_.release_at_end && t_s > path_end_s()) {
    last_hand_force_.setZero();
    return status;
  }
  Eigen::Vector3d hand = grip_.stiffness_n_m * (hand_target(t_s) - O_W) +
                         grip_.damping_n_s_m * (hand_target_velocity(t_s) - v_W);
  const double magnitude = hand.norm();
  if (magnitude > grip_.max_force_n) hand *= grip_.max_force_n / magnitude;
  last_hand_force_ = hand;
  out.O_force_on_wrist_n += hand;
  return status;
}

}  // namespace freewrist
