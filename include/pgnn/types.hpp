#pragma once
// Eigen aliases used across pgnn, all parameterised on Scalar.
#include <Eigen/Core>

namespace pgnn {

using Index = Eigen::Index;
template <class S> using VectorX = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S> using RowVectorX = Eigen::Matrix<S, 1, Eigen::Dynamic>;
template <class S> using MatrixX = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

// A time-ordered record of axis motion: position, velocity and acceleration per sample.
template <class S>
struct Motion {
  VectorX<S> q, qd, qdd;
  Index size() const { return q.size(); }
};

}  // namespace pgnn
