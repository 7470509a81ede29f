// The README's usage example: fit the physics, train PGNN-OP, save, evaluate in real time.
#include <pgnn/pgnn.hpp>
#include <pgnn/sim/roll_axis_plant.hpp>
#include <pgnn/sim/trajectory.hpp>

#include <cstdio>

int main() {
  using namespace pgnn;
  // A logged record: reference motion m (q, qd, qdd) and the applied input u [V].
  const auto ref = sim::make_training_trajectory(1);
  const sim::RollAxisPlant<double> plant{sim::RollAxisParameters<double>{}};
  const Index n = Index(ref.theta.size());
  Motion<double> m{Eigen::Map<const VectorX<double>>(ref.theta.data(), n), Eigen::Map<const VectorX<double>>(ref.dtheta.data(), n),
                   Eigen::Map<const VectorX<double>>(ref.ddtheta.data(), n)};
  VectorX<double> u(n);
  for (Index k = 0; k < n; ++k) u(k) = plant.inverse_dynamics(m.q(k), m.qd(k), m.qdd(k));

  // --- the pgnn part -------------------------------------------------------------------------
  PgnnFeedforward<RollAxisModeld> ff;                      // f = f_M(zeta) + g_phi(T)
  ff.model.base.set_phi(sim::deg2rad(20.0));                  // known tilt of the roll axis
  ff.sample_time = ref.Ts;
  const Split split = make_split(n, SplitOptions{});       // 80/10/10, interleaved with guards
  VectorX<double> zeta0(5);
  zeta0 << 5, 1, 1, 0.05, 0.05;                            // [m, J_xx, d, y, z] initial guess
  const Motion<double> mt{gather(m.q, split.train), gather(m.qd, split.train), gather(m.qdd, split.train)};
  ff.zeta = fit_physical(ff.model, mt, gather(u, split.train), zeta0).zeta;  // best physical fit
  TrainOptions<double> opt;                                // 2x30 tanh, Adam, lambda = 0.1 (OP)
  const TrainResult res = train_pgnn(ff, m, u, split, opt);
  save_model(ff, "pgnn_op.model.json");

  RealtimeFeedforward<RollAxisModeld> rt(load_model<RollAxisModeld>("pgnn_op.model.json", ref.Ts));
  const double f = rt.step(0.1, 0.2, 0.0);                 // in the 500 Hz loop: noexcept, no allocation
  // -------------------------------------------------------------------------------------------
  const auto out = ff.evaluate(m);
  std::printf("%s after %ld iterations; test residual RMS %.4f V (physics part %.4f V); f(0.1, 0.2, 0) = %.4f V\n",
              to_string(res.stop), res.iterations, rms(gather<double>(u - out.f, split.test)),
              rms(gather<double>(u - out.f_M, split.test)), f);
}
