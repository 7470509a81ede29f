#pragma once
// Rows of a record picked by index (the training rows of a split, a held-out block): the one way to
// select samples. The result is a set of samples, not a record: a selected Motion has no seams
// (`starts` is empty), so terms with state (relay, lag, hysteresis) must be evaluated on the whole
// record and their rows selected afterwards.
#include <vector>

#include "types.hpp"

namespace pgnn {

// Rows `idx` of a vector or matrix (any Eigen expression), evaluated.
template <class Derived>
typename Derived::PlainObject select_rows(const Eigen::DenseBase<Derived>& a, const std::vector<Index>& idx) {
  return a.derived()(idx, Eigen::all);
}

// Rows `idx` of q, q̇ and q̈.
template <class S>
Motion<S> select_rows(const Motion<S>& m, const std::vector<Index>& idx) {
  return Motion<S>{select_rows(m.q, idx), select_rows(m.qd, idx), select_rows(m.qdd, idx)};
}

}  // namespace pgnn
