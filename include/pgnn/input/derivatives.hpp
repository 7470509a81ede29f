#pragma once
// Discrete-time derivatives of a sampled reference. Central differences:
//   qd(k)  = (q(k+1) - q(k-1)) / (2 Ts),  qdd(k) = (q(k+1) - 2 q(k) + q(k-1)) / Ts^2.
// Edge convention (batch and streaming alike): the record is held constant before its first
// and after its last sample (q(-1) = q(0), q(N) = q(N-1)), i.e. the axis rests at the ends.
#include "../error.hpp"
#include "../types.hpp"

namespace pgnn {

template <class S>
Motion<S> central_differences(const VectorX<S>& q, S Ts) {
  if (!(Ts > S(0))) PGNN_THROW("central_differences: the sample time must be positive");
  if (q.size() < 2) PGNN_THROW("central_differences: need at least 2 samples, got " + std::to_string(q.size()));
  const Index n = q.size();
  Motion<S> m{q, VectorX<S>(n), VectorX<S>(n)};
  for (Index k = 0; k < n; ++k) {
    const S qm = q(k > 0 ? k - 1 : 0), qp = q(k + 1 < n ? k + 1 : n - 1);
    m.qd(k) = (qp - qm) / (S(2) * Ts);
    m.qdd(k) = (qp - S(2) * q(k) + qm) / (Ts * Ts);
  }
  return m;
}

// Streaming form for a theta_d-only real-time input. push(q(k+1)) returns the derivatives of
// sample k: with a one-sample preview of the reference there is no delay; fed the current
// sample instead, the output refers to the previous sample (one sample, Ts, of delay).
template <class S>
class StreamingDifferences {
public:
  explicit StreamingDifferences(S Ts = S(1)) noexcept : Ts_(Ts) {}
  struct Sample {
    S q, qd, qdd;
    bool valid;  // false until two samples have been seen
  };
  void reset() noexcept { started_ = false; }
  void set_sample_time(S Ts) noexcept { Ts_ = Ts; }

  // Feed the next sample; returns the derivatives at the sample before it.
  Sample push(S q_next) noexcept {
    if (!started_) {
      // The record is held before its first sample, so the predecessor equals it.
      a_ = b_ = q_next;
      started_ = true;
      return Sample{q_next, S(0), S(0), false};
    }
    const Sample s{b_, (q_next - a_) / (S(2) * Ts_), (q_next - S(2) * b_ + a_) / (Ts_ * Ts_), true};
    a_ = b_;
    b_ = q_next;
    return s;
  }
  // Ends a finite record: returns the derivatives of its last sample (held after it).
  Sample flush() noexcept { return push(b_); }

private:
  S Ts_;
  S a_ = S(0), b_ = S(0);  // q(k-1), q(k)
  bool started_ = false;
};

}  // namespace pgnn
