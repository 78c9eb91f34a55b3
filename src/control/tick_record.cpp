#include "freewrist/control/tick_record.hpp"

namespace freewrist {

namespace {

// Every column of TickRecords, for resize and truncate.
template <class Columns, class Vector, class Matrix, class Jacobians>
void for_each_column(Columns& c, Vector&& vector, Matrix&& matrix, Jacobians&& jacobians) {
  vector(c.t_s);
  for (Eigen::VectorXi* v : {&c.mode, &c.fault, &c.status, &c.move, &c.estimator_fallback, &c.brakes_engaged,
                             &c.brake_failure})
    vector(*v);
  for (MatrixX3dRowMajor* m : {&c.q_active, &c.qd_filtered, &c.q_passive, &c.O_W, &c.O_T, &c.O_W_setpoint,
                               &c.O_T_setpoint, &c.O_force_at_W, &c.tau_requested, &c.tau_command})
    matrix(*m);
  jacobians(c.I_J);
}

}  // namespace

void TickRecords::resize(Eigen::Index n) {
  for_each_column(
      *this, [n](auto& v) { v.resize(n); }, [n](MatrixX3dRowMajor& m) { m.resize(n, 3); },
      [n](auto& J) { J.resize(n, 9); });
}

void TickRecords::truncate(Eigen::Index n) {
  if (n >= size()) return;
  for_each_column(
      *this, [n](auto& v) { v.conservativeResize(n); }, [n](MatrixX3dRowMajor& m) { m.conservativeResize(n, 3); },
      [n](auto& J) { J.conservativeResize(n, 9); });
}

void TickRecords::store(Eigen::Index k, const TickRecord& r) noexcept {
  t_s(k) = r.t_s;
  mode(k) = static_cast<int>(r.mode);
  fault(k) = static_cast<int>(r.fault);
  status(k) = static_cast<int>(r.status);
  move(k) = static_cast<int>(r.move);
  estimator_fallback(k) = r.estimator_fallback ? 1 : 0;
  brakes_engaged(k) = r.brakes_engaged ? 1 : 0;
  brake_failure(k) = r.brake_failure ? 1 : 0;
  q_active.row(k) = r.q_active.transpose();
  qd_filtered.row(k) = r.qd_filtered.transpose();
  q_passive.row(k) = r.q_passive.transpose();
  O_W.row(k) = r.O_W.transpose();
  O_T.row(k) = r.O_T.transpose();
  O_W_setpoint.row(k) = r.O_W_setpoint.transpose();
  O_T_setpoint.row(k) = r.O_T_setpoint.transpose();
  O_force_at_W.row(k) = r.O_force_at_W.transpose();
  tau_requested.row(k) = r.tau_requested.transpose();
  tau_command.row(k) = r.tau_command.transpose();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) I_J(k, 3 * i + j) = r.I_J(i, j);
}

}  // namespace freewrist
