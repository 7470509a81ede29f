#pragma once
// Train / validation / test split of a time-ordered record (default 80/10/10).
//  - interleaved (default): the record is cut into `segments` contiguous segments; each segment is
//    split train | validation | test in the given fractions, with `guard` samples dropped at every
//    boundary, so neighbouring (correlated) samples do not leak across the split and every region
//    of the record is represented in every part.
//  - block: one contiguous block each, in record order (train first), with guards between.
//  - random: samples assigned at random (leaks correlated neighbours; for comparison only).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "../error.hpp"
#include "../nn/random.hpp"
#include "../types.hpp"

namespace pgnn {

enum class SplitMethod { interleaved, block, random };

inline const char* split_method_name(SplitMethod m) noexcept {
  return m == SplitMethod::interleaved ? "interleaved" : (m == SplitMethod::block ? "block" : "random");
}

struct SplitOptions {
  double train = 0.8, validation = 0.1, test = 0.1;
  SplitMethod method = SplitMethod::interleaved;
  int segments = 10;
  Index guard = -1;  // samples dropped at each boundary; -1: 0.1 % of the record, at least 1
  std::uint64_t seed = 1;
};

struct Split {
  std::vector<Index> train, validation, test;
};

inline Split make_split(Index n, const SplitOptions& o) {
  const double sum = o.train + o.validation + o.test;
  if (!(o.train > 0) || !(o.validation >= 0) || !(o.test >= 0) || std::abs(sum - 1.0) > 1e-9)
    PGNN_THROW("split: the fractions train=" + std::to_string(o.train) + ", validation=" + std::to_string(o.validation) +
               ", test=" + std::to_string(o.test) + " must be non-negative, with train > 0, and sum to 1");
  if (o.method == SplitMethod::interleaved && o.segments < 1) PGNN_THROW("split: segments must be at least 1");
  const Index guard = o.guard >= 0 ? o.guard : std::max<Index>(1, Index(std::llround(0.001 * double(n))));
  Split s;
  auto emit = [&](Index a, Index b, std::vector<Index>& dst) {
    for (Index k = a; k < b; ++k) dst.push_back(k);
  };
  auto cut = [&](Index a, Index b) {  // split [a, b) into three parts with guards between
    const Index len = b - a;
    const Index nt = Index(std::llround(o.train * double(len)));
    const Index nv = Index(std::llround(o.validation * double(len)));
    const Index e1 = std::min(b, a + nt), e2 = std::min(b, a + nt + nv);  // both roundings may go up
    // One gap of `guard` samples at each boundary, taken from the part before it.
    emit(a, std::max(a, e1 - (o.validation + o.test > 0 ? guard : 0)), s.train);
    if (nv > 0) emit(e1, std::max(e1, e2 - (o.test > 0 ? guard : 0)), s.validation);
    if (o.test > 0) emit(std::min(e2, b), b, s.test);
  };
  switch (o.method) {
    case SplitMethod::block:
      cut(0, n);
      break;
    case SplitMethod::interleaved: {
      for (int g = 0; g < o.segments; ++g) {
        const Index a = Index(double(n) * g / o.segments), b = Index(double(n) * (g + 1) / o.segments);
        // Guard between one segment's test part and the next segment's training part.
        cut(a + (g > 0 && o.validation + o.test > 0 ? guard : 0), b);
      }
      break;
    }
    case SplitMethod::random: {
      SplitMix64 rng(o.seed);
      for (Index k = 0; k < n; ++k) {
        const double r = rng.uniform();
        (r < o.train ? s.train : (r < o.train + o.validation ? s.validation : s.test)).push_back(k);
      }
      break;
    }
  }
  const Index need = 2;
  if (Index(s.train.size()) < need || (o.validation > 0 && s.validation.empty()) || (o.test > 0 && s.test.empty()))
    PGNN_THROW("split: the record of " + std::to_string(n) + " samples is too short for the " + split_method_name(o.method) +
               " split (train " + std::to_string(s.train.size()) + ", validation " + std::to_string(s.validation.size()) +
               ", test " + std::to_string(s.test.size()) + " samples)");
  return s;
}

}  // namespace pgnn
