// A downstream program built against the installed pgnn package.
#include <pgnn/pgnn.hpp>

#include <cstdio>

int main() {
  pgnn::PgnnFeedforward<pgnn::RollAxisModeld> ff;
  ff.zeta.resize(5);
  ff.zeta << 10, 2, 2.5, 0.022, -0.013;
  ff.net = pgnn::Mlpd(4, {30, 30});
  ff.net.init_glorot(1);
  ff.sample_time = 0.002;
  pgnn::RealtimeFeedforward<pgnn::RollAxisModeld> rt(ff);
  const double f = rt.step(0.1, 0.2, 0.3);
  std::printf("pgnn %s: f = %.6f\n", pgnn::kVersion, f);
  return f == f ? 0 : 1;
}
