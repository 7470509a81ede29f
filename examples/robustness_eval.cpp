// Does the default preprocessing work on logs it was not tuned on? Runs the synthetic logs of
// include/pgnn/preprocess/robustness.hpp (sample rates, encoders, noise levels, trajectory
// families, lengths, open and closed loop, linear and roll axis, an exact physical model) and
// compares the physical fit's held-out residual (in units of the input noise) with the default
// cut-off against the best fixed cut-off in hindsight (a grid, 4 per octave, reaching an octave
// below the lowest cut-off either rule may choose).
//
//   robustness_eval [--quick] [--tune] [--only TEXT] [--seeds A B] [--margin X] [--scale X]
//                   [--per-octave N] [--settling-fraction X] [--extended-fraction X] [--extension-gain X] [--no-refine]
//                   [--keep-unreliable]
//                   [--tolerance X] [--max-rise OCTAVES] [--blocks N] [--folds N] [--more-tests K] [--train-records K]
//     --quick  a CI-sized subset (seconds); --tune: the tuning seed 1 (default: report seeds
//     101..102, never used for a choice); --seeds A B: seeds A..B; --only TEXT: scenarios whose
//     name contains TEXT; the rest set the model-free criterion, the model-based search and score
//     (--keep-unreliable: the model-based choice even where it says it is unreliable).
// Per scenario: the physical fit on a training record, its RMS on an independent test record (the
// rows every cut-off compared keeps). "default" is what pgnn fit and discover do without --cutoff
// (examples/cli/cutoff.hpp): the model-based choice (choose_cutoff_by_model with
// physical_validation_score) on the training record, the model-free noise-floor rule where that
// choice fails; "model-free" is the noise-floor rule alone (prepare_record without a model).
// "pooled": the default and the best fixed cut-off over the test record and K further independent
// ones (--more-tests K, default 4), i.e. on the scenario's logs in general, where one test
// record's best cut-off scatters with its trajectory draw; "oracle": the pooled best cut-off on
// the one test record, over that record's best: what a rule that knew the scenario's best
// cut-off would score on the single-record measure (its ceiling, not a rule one can run); "own":
// the test record's own best cut-off on the pool, over the pooled best: what knowing one record's
// best exactly buys on the scenario's logs in general (a ceiling for a rule that learns from one
// record).
// --train-records K (default 1): K independent training records, all fitted on and all seen by the
// cut-off choice, as pgnn fit does with --data given K times; the best in hindsight is then that of
// the fit on all K.
#include <pgnn/preprocess/robustness.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

using namespace pgnn;
using namespace pgnn::preprocess::robustness;

// Counts of one ratio (a figure over the best in hindsight) over the scenarios.
struct Tally {
  int within = 0, within2 = 0;  // <= 1.2x, <= 2x
  double worst = 0;
  void add(double q) { within += q <= 1.2, within2 += q <= 2, worst = std::max(worst, q); }
};

int main(int argc, char** argv) {
  bool quick = false, tune = false;
  std::string only;
  preprocess::RecordOptions base;
  SearchSettings ss;
  std::uint64_t seed_a = 0, seed_b = 0;
  int more_tests = 4, train_records = 1;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) quick = true;
    else if (!std::strcmp(argv[i], "--tune")) tune = true;
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
    else if (!std::strcmp(argv[i], "--margin") && i + 1 < argc) base.criterion.margin = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--scale") && i + 1 < argc) base.criterion.scale = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--per-octave") && i + 1 < argc) ss.search.per_octave = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--settling-fraction") && i + 1 < argc) ss.search.settling_fraction = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--no-refine")) ss.search.refine = false;
    else if (!std::strcmp(argv[i], "--keep-unreliable")) ss.unreliable_fallback = false;
    else if (!std::strcmp(argv[i], "--extended-fraction") && i + 1 < argc) ss.search.extended_fraction = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--extension-gain") && i + 1 < argc) ss.search.extension_gain = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--tolerance") && i + 1 < argc) ss.search.tolerance = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--max-rise") && i + 1 < argc) ss.search.max_rise_octaves = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--blocks") && i + 1 < argc) ss.blocks = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--folds") && i + 1 < argc) ss.folds = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--more-tests") && i + 1 < argc) more_tests = std::max(0, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--train-records") && i + 1 < argc) train_records = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--seeds") && i + 2 < argc)
      seed_a = std::strtoull(argv[i + 1], nullptr, 10), seed_b = std::strtoull(argv[i + 2], nullptr, 10), i += 2;
    else {
      std::fprintf(stderr,
                   "usage: robustness_eval [--quick] [--tune] [--only TEXT] [--seeds A B] [--margin X] [--scale X] "
                   "[--per-octave N] [--settling-fraction X] [--extended-fraction X] [--extension-gain X] [--no-refine] "
                   "[--keep-unreliable] "
                   "[--tolerance X] [--max-rise OCTAVES] [--blocks N] [--folds N] [--more-tests K] [--train-records K]\n");
      return 2;
    }
  }
  std::vector<std::uint64_t> seeds = tune ? std::vector<std::uint64_t>{1} : std::vector<std::uint64_t>{101, 102};
  if (seed_b >= seed_a && seed_a > 0) {
    seeds.clear();
    for (std::uint64_t k = seed_a; k <= seed_b; ++k) seeds.push_back(k);
  }
  std::printf(
      "# seeds %llu..%llu%s (tuning seed 1, report seeds 101..102); model-free criterion margin %g, scale %g; "
      "model-based search %d per octave, settling <= %g of the record (%g for a gain over %g), refine %s, tolerance %g up to %g "
      "octaves, "
      "%d blocks in %d folds, unreliable choices %s; %d training record%s per scenario\n",
      (unsigned long long)seeds.front(), (unsigned long long)seeds.back(), quick ? ", first only (--quick)" : "",
      base.criterion.margin, base.criterion.scale, ss.search.per_octave, ss.search.settling_fraction, ss.search.extended_fraction,
      ss.search.extension_gain, ss.search.refine ? "on" : "off", ss.search.tolerance, ss.search.max_rise_octaves, ss.blocks,
      ss.folds, ss.unreliable_fallback ? "to the model-free rule" : "kept", train_records, train_records == 1 ? "" : "s");
  std::printf(
      "# held-out RMS / input noise: default (what pgnn fit and discover do without --cutoff: the model-based "
      "choice, the model-free rule where it fails, marked F; E: below the grid's floor, for a clear gain; L: the choice says the "
      "record's length limited it) | model-free "
      "rule alone | best fixed cut-off in "
      "hindsight; then the cut-offs [Hz] and default / best; pooled over %d further test records: default, best, its "
      "cut-off [Hz], default / best; oracle: the pooled best cut-off on the test record / that record's best; own: the test "
      "record's best cut-off on the pool / the pooled best; W: the "
      "derivative-noise warning at the default cut-off\n",
      more_tests);
  int total = 0, limited = 0, missed_limited = 0, extended = 0;
  Tally single, free_rule, pooled, oracle, own;
  int fits[3] = {0, 0, 0}, warned[3] = {0, 0, 0};  // the pooled best leaves >= 2x, 1.2-2x, <= 1.2x the input noise
  std::vector<std::string> misses;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::uint64_t seed : seeds) {
    for (const Scenario& s : scenarios(quick, seed)) {
      if (!only.empty() && s.name().find(only) == std::string::npos) continue;
      const Result R = evaluate_scenario(s, base, ss, more_tests, train_records - 1);
      const double q = R.dflt / R.best, qf = R.free / R.best, qp = R.dflt_pooled / R.best_pooled;
      ++total;
      single.add(q), free_rule.add(qf), pooled.add(qp), oracle.add(R.oracle / R.best), own.add(R.own_pooled / R.best_pooled);
      // The derivative-noise warning against the best fixed cut-off's residual: where even that is
      // 2x the input noise, the derivative estimate limits the fit; near 1x, nothing does.
      const int band = R.best_pooled >= 2 ? 0 : R.best_pooled > 1.2 ? 1 : 2;
      ++fits[band], warned[band] += R.noise_warned;
      limited += R.limited, missed_limited += R.limited && q > 1.2, extended += R.extended;
      char line[480];
      std::snprintf(line, sizeof line,
                    "%s seed %-3llu | %7.3f%s%s %7.3f %7.3f | %8.4g %8.4g %8.4g | %5.2fx | pooled %7.3f %7.3f %8.4g %5.2fx | "
                    "oracle %5.2fx | own %5.2fx%s%s",
                    s.name().c_str(), (unsigned long long)seed, R.dflt,
                    R.fallback   ? "F"
                    : R.extended ? "E"
                                 : " ",
                    R.limited ? "L" : " ", R.free, R.best, R.fc_default, R.fc_free, R.fc_best, q, R.dflt_pooled, R.best_pooled,
                    R.fc_best_pooled, qp, R.oracle / R.best, R.own_pooled / R.best_pooled, R.noise_warned ? " W" : "",
                    q > 1.2 || qp > 1.2 ? "  <- default > 1.2x best" : "");
      std::printf("%s\n", line);
      if (q > 1.2 || qp > 1.2) misses.push_back(line);
      std::fflush(stdout);
    }
    if (quick) break;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "# %d scenarios; default: within 1.2x of the best in hindsight %d (%.1f %%), within 2x %d (%.1f %%), "
      "worst %.2fx; below the floor (E) %d; flagged as limited by the record's length (L) %d, of them beyond 1.2x %d; "
      "model-free rule alone: within 1.2x %d (%.1f %%), worst %.2fx; %.0f s\n"
      "# pooled over the test record and %d further ones: default within 1.2x of the best fixed cut-off %d (%.1f %%), "
      "within 2x %d (%.1f %%), worst %.2fx\n"
      "# the pooled best cut-off on the test record alone (a choice knowing the scenario's best cut-off for its logs "
      "in general): within 1.2x of that record's best %d (%.1f %%), within 2x %d (%.1f %%), worst %.2fx\n"
      "# the test record's own best cut-off on the pool (knowing one record's best exactly): within 1.2x of the pooled "
      "best %d (%.1f %%), within 2x %d (%.1f %%), worst %.2fx\n",
      total, single.within, 100.0 * single.within / total, single.within2, 100.0 * single.within2 / total, single.worst, extended,
      limited, missed_limited, free_rule.within, 100.0 * free_rule.within / total, free_rule.worst, secs, more_tests,
      pooled.within, 100.0 * pooled.within / total, pooled.within2, 100.0 * pooled.within2 / total, pooled.worst, oracle.within,
      100.0 * oracle.within / total, oracle.within2, 100.0 * oracle.within2 / total, oracle.worst, own.within,
      100.0 * own.within / total, own.within2, 100.0 * own.within2 / total, own.worst);
  std::printf(
      "# derivative-noise warning (W) at the default cut-off: where the pooled best fixed cut-off gives >= 2x the input "
      "noise %d of %d, 1.2-2x %d of %d, <= 1.2x %d of %d\n",
      warned[0], fits[0], warned[1], fits[1], warned[2], fits[2]);
  for (const std::string& m : misses) std::printf("# miss: %s\n", m.c_str());
  return 0;
}
