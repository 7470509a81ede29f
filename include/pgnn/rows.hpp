#pragma once
// Rows of a record picked by index (the training rows of a split, a held-out block): the one way to
// select samples. A selected Motion has a seam (`starts`) wherever the rows skip samples and at the
// record's own seams, so terms with state (hysteresis, a time shift's jerk, a user's lag) restart
// there instead of running across the samples left out in between.
#include <vector>

#include "types.hpp"

namespace pgnn {

// Rows `idx` of a vector or matrix (any Eigen expression), evaluated.
template <class Derived>
typename Derived::PlainObject select_rows(const Eigen::DenseBase<Derived>& a, const std::vector<Index>& idx) {
  return a.derived()(idx, Eigen::all);
}

// Rows `idx` of q, q̇ and q̈, with a seam before every row that does not follow its predecessor in
// the record or that starts one of the record's own records.
template <class S>
Motion<S> select_rows(const Motion<S>& m, const std::vector<Index>& idx) {
  Motion<S> out{select_rows(m.q, idx), select_rows(m.qd, idx), select_rows(m.qdd, idx)};
  for (std::size_t k = 1; k < idx.size(); ++k)
    if (idx[k] != idx[k - 1] + 1 || m.starts_record(idx[k])) out.starts.push_back(Index(k));
  return out;
}

}  // namespace pgnn
