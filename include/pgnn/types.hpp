#pragma once
// Eigen aliases used across pgnn, all parameterised on Scalar.
#include <algorithm>
#include <vector>

#include <Eigen/Core>

namespace pgnn {

using Index = Eigen::Index;
template <class S>
using VectorX = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S>
using RowVectorX = Eigen::Matrix<S, 1, Eigen::Dynamic>;
template <class S>
using MatrixX = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

// A time-ordered record of axis motion: position, velocity and acceleration per sample.
// Several recordings can be held back to back: `starts` lists the first sample of every record
// after the first (ascending, each in (0, size())). Stateful parts (the relay of the network
// input, effect states such as hysteresis) restart at every seam; empty: one record.
template <class S>
struct Motion {
  VectorX<S> q, qd, qdd;
  std::vector<Index> starts{};
  Index size() const { return q.size(); }
  // True at the first sample of every record (sample 0 included).
  bool starts_record(Index k) const noexcept { return k == 0 || std::binary_search(starts.begin(), starts.end(), k); }
};

// Records joined back to back, with their seams in `starts`.
template <class S>
Motion<S> concatenate(const std::vector<Motion<S>>& records) {
  Motion<S> out;
  Index n = 0;
  for (const auto& r : records) n += r.size();
  out.q.resize(n);
  out.qd.resize(n);
  out.qdd.resize(n);
  Index at = 0;
  for (const auto& r : records) {
    if (r.size() == 0) continue;
    if (at > 0) out.starts.push_back(at);
    for (Index s : r.starts) out.starts.push_back(at + s);
    out.q.segment(at, r.size()) = r.q;
    out.qd.segment(at, r.size()) = r.qd;
    out.qdd.segment(at, r.size()) = r.qdd;
    at += r.size();
  }
  return out;
}

}  // namespace pgnn
