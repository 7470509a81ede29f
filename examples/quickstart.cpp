// The README's usage example as a complete program: fit the physics, train PGNN-OP, save, load,
// evaluate in real time. README.md quotes the function pgnn_part() verbatim.
#include <pgnn/pgnn.hpp>
#include <pgnn/sim/roll_axis_plant.hpp>
#include <pgnn/sim/trajectory.hpp>

#include <cstdio>

using namespace pgnn;

// m: time-ordered reference motion {q, qd, qdd}; u: the applied input [V]; Ts: sample time [s];
// phi: the known tilt of the roll axis [rad].
double pgnn_part(const Motion<double>& m, const VectorX<double>& u, double Ts, double phi) {
  PgnnFeedforward<RollAxisModeld> ff;  // f = f_M(zeta) + g_phi(T)
  ff.model.base.set_phi(phi);
  ff.sample_time = Ts;
  const Split split = make_split(m.size(), SplitOptions{});       // 80/10/10, interleaved with guards
  const VectorX<double> zeta0 = RollAxisModeld::initial_guess();  // [m, J_xx, d, y, z]
  const Motion<double> mt = select_rows(m, split.train);
  ff.zeta = fit_physical(ff.model, mt, select_rows(u, split.train), zeta0).zeta;  // best physical fit
  TrainOptions<double> opt;                                                       // 2x30 tanh, Adam, lambda = 0.1 (OP)
  const TrainResult res = train_pgnn(ff, m, u, split, opt);
  std::printf("%s after %ld iterations; test RMS of u - f: %.4f V\n", to_string(res.stop), res.iterations,
              rms(select_rows(u - ff.evaluate(m).f, split.test)));
  save_model(ff, "pgnn_op.model.json");

  // In the controller: after construction nothing allocates, throws or locks.
  RealtimeFeedforward<RollAxisModeld> rt(load_model<RollAxisModeld>("pgnn_op.model.json", Ts));
  return rt.step(0.1, 0.2, 0.0);  // once per sample: (q_d, qd_d, qdd_d)
}

int main() {
  // A logged record, here simulated: the reference motion and the plant's input for it.
  const auto ref = sim::make_training_trajectory(1);
  const sim::RollAxisParameters<double> par{};
  const sim::RollAxisPlant<double> plant{par};
  const Index n = Index(ref.theta.size());
  Motion<double> m{Eigen::Map<const VectorX<double>>(ref.theta.data(), n),
                   Eigen::Map<const VectorX<double>>(ref.dtheta.data(), n),
                   Eigen::Map<const VectorX<double>>(ref.ddtheta.data(), n)};
  VectorX<double> u(n);
  for (Index k = 0; k < n; ++k) u(k) = plant.inverse_dynamics(m.q(k), m.qd(k), m.qdd(k));

  const double f = pgnn_part(m, u, ref.Ts, par.phi);
  std::printf("real-time f(0.1 rad, 0.2 rad/s, 0) = %.4f V\n", f);
}
