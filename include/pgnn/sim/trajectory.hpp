#pragma once
// Smooth point-to-point reference trajectories for the C-arc roll axis.
//
// Each move uses a cosine-smoothed ("sine-squared") acceleration pulse, a cruise phase and a
// mirrored deceleration pulse:
//   a(tau) = A (1 - cos(2 pi tau / Ta)) / 2   on [0, Ta]
// so position, velocity, acceleration and jerk are all continuous (peak jerk A pi / Ta). The
// position, velocity and acceleration are evaluated analytically from the same formulas, so they
// are exact derivatives of one another. Moves are separated by stationary dwells.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "pgnn/error.hpp"

namespace pgnn::sim {

template <class Scalar>
constexpr Scalar deg2rad(Scalar deg) noexcept {
  return deg * static_cast<Scalar>(3.14159265358979323846) / static_cast<Scalar>(180);
}
template <class Scalar>
constexpr Scalar rad2deg(Scalar rad) noexcept {
  return rad * static_cast<Scalar>(180) / static_cast<Scalar>(3.14159265358979323846);
}

// One move to an absolute target, all quantities in rad, s. j_max = infinity disables the jerk
// limit (the cosine pulse then has peak jerk a_max pi / Ta).
template <class Scalar = double>
struct Move {
  Scalar target{};
  Scalar v_max{};
  Scalar a_max{};
  Scalar j_max{std::numeric_limits<Scalar>::infinity()};
  Scalar dwell{};  // stationary time after the move
};

template <class Scalar = double>
struct ReferenceSample {
  Scalar theta{};
  Scalar dtheta{};
  Scalar ddtheta{};
};

// The analytic profile of a sequence of moves starting at rest at theta_start.
template <class Scalar = double>
class PointToPointProfile {
public:
  PointToPointProfile(Scalar theta_start, Scalar initial_dwell, const std::vector<Move<Scalar>>& moves)
      : theta_start_(theta_start), initial_dwell_(initial_dwell) {
    if (!(initial_dwell >= 0)) throw Error("PointToPointProfile: initial_dwell must be >= 0");
    Scalar t = initial_dwell;
    Scalar theta = theta_start;
    segments_.reserve(moves.size());
    for (std::size_t i = 0; i < moves.size(); ++i) {
      const Move<Scalar>& mv = moves[i];
      if (!(mv.v_max > 0) || !(mv.a_max > 0) || !(mv.j_max > 0) || !(mv.dwell >= 0))
        throw Error("PointToPointProfile: move " + std::to_string(i) + " needs v_max, a_max, j_max > 0 and dwell >= 0");
      Segment s;
      s.t0 = t;
      s.theta0 = theta;
      const Scalar delta = mv.target - theta;
      s.dir = delta < 0 ? Scalar(-1) : Scalar(1);
      s.distance = std::abs(delta);
      plan(s, mv.v_max, mv.a_max, mv.j_max);
      s.t_stop = s.t0 + 2 * s.Ta + s.Tc;
      s.t_end = s.t_stop + mv.dwell;
      segments_.push_back(s);
      t = s.t_end;
      theta = mv.target;
    }
    duration_ = t;
  }

  Scalar duration() const noexcept { return duration_; }

  ReferenceSample<Scalar> evaluate(Scalar t) const noexcept {
    if (segments_.empty() || t < segments_.front().t0) return {theta_start_, Scalar(0), Scalar(0)};
    // Last segment with t0 <= t.
    auto it = std::upper_bound(segments_.begin(), segments_.end(), t, [](Scalar tt, const Segment& s) { return tt < s.t0; });
    const Segment& s = *(it - 1);
    const Scalar p_end = s.distance;
    if (t >= s.t_stop) return {s.theta0 + s.dir * p_end, Scalar(0), Scalar(0)};
    const Scalar pi = static_cast<Scalar>(3.14159265358979323846);
    const Scalar tau = t - s.t0;
    const Scalar c = s.Ta / (2 * pi);
    Scalar p, v, a;
    if (tau < s.Ta) {
      const Scalar w = tau / c;
      a = s.A * (1 - std::cos(w)) / 2;
      v = s.A / 2 * (tau - c * std::sin(w));
      p = s.A / 2 * (tau * tau / 2 + c * c * (std::cos(w) - 1));
    } else if (tau < s.Ta + s.Tc) {
      a = 0;
      v = s.V;
      p = s.V * s.Ta / 2 + s.V * (tau - s.Ta);
    } else {
      const Scalar sg = tau - s.Ta - s.Tc;
      const Scalar w = sg / c;
      a = -s.A * (1 - std::cos(w)) / 2;
      v = s.V - s.A / 2 * (sg - c * std::sin(w));
      p = s.V * s.Ta / 2 + s.V * s.Tc + s.V * sg - s.A / 2 * (sg * sg / 2 + c * c * (std::cos(w) - 1));
    }
    return {s.theta0 + s.dir * p, s.dir * v, s.dir * a};
  }

private:
  struct Segment {
    Scalar t0{}, theta0{}, dir{1}, distance{};
    Scalar A{}, V{}, Ta{}, Tc{};  // peak acceleration, cruise velocity, pulse and cruise durations
    Scalar t_stop{}, t_end{};
  };

  // Peak velocity reached with peak acceleration a over the distance.
  static Scalar cruise_velocity(Scalar distance, Scalar v_max, Scalar a) noexcept {
    return std::min(v_max, std::sqrt(distance * a / 2));
  }
  static Scalar peak_jerk(Scalar distance, Scalar v_max, Scalar a) noexcept {
    const Scalar pi = static_cast<Scalar>(3.14159265358979323846);
    return a * a * pi / (2 * cruise_velocity(distance, v_max, a));  // a pi / Ta, Ta = 2 V / a
  }

  static void plan(Segment& s, Scalar v_max, Scalar a_max, Scalar j_max) noexcept {
    if (s.distance <= std::numeric_limits<Scalar>::epsilon()) {
      s.distance = 0;
      return;  // a pure dwell
    }
    Scalar a = a_max;
    if (peak_jerk(s.distance, v_max, a) > j_max) {
      // Peak jerk grows monotonically with a: bisect for the largest admissible a.
      Scalar lo = 0, hi = a_max;
      for (int i = 0; i < 200 && hi - lo > hi * std::numeric_limits<Scalar>::epsilon() * 4; ++i) {
        const Scalar mid = (lo + hi) / 2;
        (peak_jerk(s.distance, v_max, mid) > j_max ? hi : lo) = mid;
      }
      a = lo;
    }
    s.A = a;
    s.V = cruise_velocity(s.distance, v_max, a);
    s.Ta = 2 * s.V / a;
    s.Tc = std::max(Scalar(0), (s.distance - s.V * s.Ta) / s.V);
  }

  Scalar theta_start_{};
  Scalar initial_dwell_{};
  Scalar duration_{};
  std::vector<Segment> segments_;
};

// A reference sampled at Ts: sample k is at time k Ts.
template <class Scalar = double>
struct Trajectory {
  Scalar Ts{};
  std::vector<Scalar> theta, dtheta, ddtheta;

  std::size_t size() const noexcept { return theta.size(); }
  Scalar time(std::size_t k) const noexcept { return static_cast<Scalar>(k) * Ts; }
  Scalar duration() const noexcept { return size() == 0 ? Scalar(0) : time(size() - 1); }
};

// Samples [0, duration] (inclusive of the last full sample).
template <class Scalar>
Trajectory<Scalar> sample(const PointToPointProfile<Scalar>& profile, Scalar Ts) {
  if (!(Ts > 0)) throw Error("sample: Ts must be > 0");
  const auto n = static_cast<std::size_t>(std::floor(profile.duration() / Ts)) + 1;
  Trajectory<Scalar> tr;
  tr.Ts = Ts;
  tr.theta.resize(n);
  tr.dtheta.resize(n);
  tr.ddtheta.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const ReferenceSample<Scalar> r = profile.evaluate(static_cast<Scalar>(k) * Ts);
    tr.theta[k] = r.theta;
    tr.dtheta[k] = r.dtheta;
    tr.ddtheta[k] = r.ddtheta;
  }
  return tr;
}

// Limits shared by the generated training and evaluation trajectories.
struct TrajectoryLimits {
  static constexpr double range_deg = 60.0;  // |theta| <= 60 deg
  static constexpr double v_min_deg = 10.0;  // per-move velocity limit drawn in [v_min, v_max]
  static constexpr double v_max_deg = 18.0;
  static constexpr double a_min_deg = 20.0;  // per-move acceleration limit drawn in [a_min, a_max]
  static constexpr double a_max_deg = 35.0;
  static constexpr double j_max_deg = 150.0;  // deg/s^3, keeps small moves gentle
  static constexpr double dwell_min = 0.2;    // s
  static constexpr double dwell_max = 1.0;    // s
};

namespace detail {

inline double uniform(std::mt19937_64& rng, double lo, double hi) {
  // 53 random bits -> [0, 1): identical on every standard library.
  const double u = static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
  return lo + (hi - lo) * u;
}

inline Move<double> random_limits_move(std::mt19937_64& rng, double target_deg) {
  using L = TrajectoryLimits;
  Move<double> m;
  m.target = deg2rad(target_deg);
  m.v_max = deg2rad(uniform(rng, L::v_min_deg, L::v_max_deg));
  m.a_max = deg2rad(uniform(rng, L::a_min_deg, L::a_max_deg));
  m.j_max = deg2rad(L::j_max_deg);
  m.dwell = uniform(rng, L::dwell_min, L::dwell_max);
  return m;
}

// Small (0.5..8 deg, as for step-and-shoot) or large (>= 15 deg) random move from pos_deg.
inline double random_target_deg(std::mt19937_64& rng, double pos_deg, double p_small) {
  const double r = TrajectoryLimits::range_deg;
  if (uniform(rng, 0.0, 1.0) < p_small) {
    double step = uniform(rng, 0.5, 8.0);
    if (uniform(rng, 0.0, 1.0) < 0.5) step = -step;
    if (pos_deg + step > r || pos_deg + step < -r) step = -step;
    return pos_deg + step;
  }
  for (;;) {
    const double t = uniform(rng, -r, r);
    if (std::abs(t - pos_deg) >= 15.0) return t;
  }
}

// Random moves from pos_deg until the estimated time t reaches t_end, then a move back to 0.
inline void append_random_moves(std::mt19937_64& rng, std::vector<Move<double>>& moves, double pos_deg, double t, double t_end,
                                double p_small) {
  while (t < t_end) {
    const double target = random_target_deg(rng, pos_deg, p_small);
    const Move<double> m = random_limits_move(rng, target);
    // Rough duration estimate; the exact one comes from the profile.
    t += std::abs(target - pos_deg) / rad2deg(m.v_max) + 2.0 * rad2deg(m.v_max) / rad2deg(m.a_max) + m.dwell;
    moves.push_back(m);
    pos_deg = target;
  }
  moves.push_back(random_limits_move(rng, 0.0));
}

}  // namespace detail

// About 90 s of random small and large moves over -60..+60 deg; Ts = 1/500 s gives ~45k samples.
inline Trajectory<double> make_training_trajectory(std::uint64_t seed, double Ts = 1.0 / 500.0) {
  std::mt19937_64 rng(seed);
  std::vector<Move<double>> moves;
  double pos = 0.0, t = 0.5;
  // Visit both ends of the range at full speed first so the data set always covers them.
  for (double target : {-60.0, 60.0}) {
    Move<double> m = detail::random_limits_move(rng, target);
    m.v_max = deg2rad(TrajectoryLimits::v_max_deg);
    m.a_max = deg2rad(TrajectoryLimits::a_max_deg);
    moves.push_back(m);
    t += std::abs(target - pos) / TrajectoryLimits::v_max_deg + m.dwell;
    pos = target;
  }
  detail::append_random_moves(rng, moves, pos, t, 88.0, 0.35);
  return sample(PointToPointProfile<double>(0.0, 0.5, moves), Ts);
}

// About 45 s with a different structure: a full sweep, a step-and-shoot series, then random moves
// drawn from an independent stream. Same velocity and acceleration limits as training.
inline Trajectory<double> make_evaluation_trajectory(std::uint64_t seed, double Ts = 1.0 / 500.0) {
  std::mt19937_64 rng(seed ^ 0x9E3779B97F4A7C15ULL);
  rng.discard(7);  // decorrelate further from the training stream for equal seeds
  using L = TrajectoryLimits;
  std::vector<Move<double>> moves;
  auto add = [&](double target_deg, double v_deg, double a_deg, double dwell) {
    moves.push_back({deg2rad(target_deg), deg2rad(v_deg), deg2rad(a_deg), deg2rad(L::j_max_deg), dwell});
  };
  add(-55.0, 16.0, 30.0, 0.5);
  add(58.0, L::v_max_deg, L::a_max_deg, 0.8);
  double pos = 58.0;
  const int shots = 8;
  for (int i = 0; i < shots; ++i) {
    pos -= detail::uniform(rng, 2.0, 6.0);
    add(pos, 12.0, 25.0, detail::uniform(rng, 0.2, 0.5));
  }
  detail::append_random_moves(rng, moves, pos, PointToPointProfile<double>(0.0, 0.5, moves).duration(), 38.0, 0.25);
  return sample(PointToPointProfile<double>(0.0, 0.5, moves), Ts);
}

// About 45 s for choosing hyper-parameters, so that the evaluation trajectory is never used for a
// choice: the evaluation trajectory's kinds of motion mirrored and re-drawn (a sweep from the other
// end at other limits, a step-and-shoot series upwards, then random moves from a third stream).
inline Trajectory<double> make_selection_trajectory(std::uint64_t seed, double Ts = 1.0 / 500.0) {
  std::mt19937_64 rng(seed ^ 0xC2B2AE3D27D4EB4FULL);
  rng.discard(13);
  using L = TrajectoryLimits;
  std::vector<Move<double>> moves;
  auto add = [&](double target_deg, double v_deg, double a_deg, double dwell) {
    moves.push_back({deg2rad(target_deg), deg2rad(v_deg), deg2rad(a_deg), deg2rad(L::j_max_deg), dwell});
  };
  add(52.0, 14.0, 26.0, 0.6);
  add(-57.0, L::v_max_deg, L::a_max_deg, 0.7);
  double pos = -57.0;
  for (int i = 0; i < 8; ++i) {
    pos += detail::uniform(rng, 2.0, 6.0);
    add(pos, 11.0, 22.0, detail::uniform(rng, 0.2, 0.5));
  }
  detail::append_random_moves(rng, moves, pos, PointToPointProfile<double>(0.0, 0.5, moves).duration(), 38.0, 0.25);
  return sample(PointToPointProfile<double>(0.0, 0.5, moves), Ts);
}

}  // namespace pgnn::sim
