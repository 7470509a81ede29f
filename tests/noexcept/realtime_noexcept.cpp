// The real-time headers build and run with -fno-exceptions (no Catch2 here: it needs exceptions).
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/realtime/realtime_feedforward.hpp>

#include <cmath>
#include <cstdio>

#if defined(__cpp_exceptions) || defined(__EXCEPTIONS)
#error "this test must be compiled with -fno-exceptions"
#endif

int main() {
  pgnn::PgnnFeedforward<pgnn::RollAxisModeld> ff;
  ff.zeta.resize(5);
  ff.zeta << 10, 2, 2.5, 0.022, -0.013;
  ff.net = pgnn::Mlpd(4, {30, 30});
  ff.net.init_glorot(1);
  ff.sample_time = 0.002;
  pgnn::RealtimeFeedforward<pgnn::RollAxisModeld> rt(ff);
  pgnn::RealtimeFeedforward2x30<pgnn::RollAxisModeld> rtf(ff);
  double worst = 0;
  for (int k = 0; k < 1000; ++k) {
    const double q = 0.5 * std::sin(0.01 * k), qd = 0.005 * std::cos(0.01 * k), qdd = -5e-5 * std::sin(0.01 * k);
    worst = std::fmax(worst, std::fabs(rt.step(q, qd, qdd) - rtf.step(q, qd, qdd)));
  }
  std::printf("realtime_noexcept: max |runtime - fixed| = %g\n", worst);
  return worst < 1e-9 ? 0 : 1;
}
