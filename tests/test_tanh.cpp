// pgnn::tanh_inplace: accuracy against a higher-precision reference, special values, exact odd
// symmetry, per-element determinism (batch == one by one) and no heap allocation.

// Eigen allocates with malloc, not operator new: make its run-time malloc check count, also in
// Release builds (eigen_assert is otherwise compiled out).
#include <atomic>
namespace {
std::atomic<long> g_eigen_assert_failures{0};
}
#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) ((x) ? (void)0 : (void)++g_eigen_assert_failures)
#include <pgnn/nn/tanh.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <random>
#include <vector>

// Count heap allocations so the test can prove the kernel never allocates.
namespace {
std::atomic<long> g_allocations{0};
}
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
// The nothrow forms too, so every allocation pairs malloc with free (AddressSanitizer checks it).
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  ++g_allocations;
  return std::malloc(n == 0 ? 1 : n);
}
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }

namespace {

template <class Scalar>
using Ref = std::conditional_t<std::is_same_v<Scalar, double>, long double, double>;

template <class Scalar>
bool same_bits(Scalar a, Scalar b) {
  return std::memcmp(&a, &b, sizeof(Scalar)) == 0;
}

template <class Scalar>
struct ErrorStats {
  double max_ulp = 0;
  double max_rel = 0;
  double worst_x = 0;
};

// Error of y = tanh(x) against the reference, in ulps of the correctly rounded result and relative.
template <class Scalar>
void accumulate(ErrorStats<Scalar>& st, Scalar x, Scalar y) {
  const Ref<Scalar> ref = std::tanh(static_cast<Ref<Scalar>>(x));
  const Scalar r = static_cast<Scalar>(ref);
  if (r == 0) {
    REQUIRE(y == 0);
    return;
  }
  const Ref<Scalar> ulp = std::nextafter(std::fabs(r), std::numeric_limits<Scalar>::infinity()) - std::fabs(r);
  const double e_ulp = static_cast<double>(std::fabs(static_cast<Ref<Scalar>>(y) - ref) / ulp);
  const double e_rel = static_cast<double>(std::fabs((static_cast<Ref<Scalar>>(y) - ref) / ref));
  if (e_ulp > st.max_ulp) {
    st.max_ulp = e_ulp;
    st.worst_x = static_cast<double>(x);
  }
  if (e_rel > st.max_rel) st.max_rel = e_rel;
}

template <class Scalar>
std::vector<Scalar> sweep_points() {
  std::vector<Scalar> xs;
  const int n = 1000000;
  for (int i = 0; i <= n; ++i) xs.push_back(static_cast<Scalar>(-20.0 + 40.0 * i / n));
  // Around the branch switch at 0.625 and the saturation region.
  for (int i = -2000; i <= 2000; ++i) {
    xs.push_back(static_cast<Scalar>(0.625 + i * 1e-6));
    xs.push_back(static_cast<Scalar>(-0.625 + i * 1e-6));
  }
  // Tiny values (log-spaced) down to the smallest normal.
  const double lo = std::log10(static_cast<double>(std::numeric_limits<Scalar>::min()));
  for (int i = 0; i <= 20000; ++i) {
    const Scalar t = static_cast<Scalar>(std::pow(10.0, lo + (-3.0 - lo) * i / 20000.0));
    xs.push_back(t);
    xs.push_back(-t);
  }
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  for (int i = 0; i < 200000; ++i) xs.push_back(static_cast<Scalar>(u(rng)));
  return xs;
}

template <class Scalar>
ErrorStats<Scalar> measure() {
  std::vector<Scalar> xs = sweep_points<Scalar>();
  std::vector<Scalar> ys = xs;
  pgnn::tanh_inplace(ys.data(), static_cast<Eigen::Index>(ys.size()));
  ErrorStats<Scalar> st;
  for (std::size_t i = 0; i < xs.size(); ++i) accumulate(st, xs[i], ys[i]);
  return st;
}

template <class Scalar>
Scalar tanh1(Scalar x) {
  pgnn::tanh_inplace(&x, 1);
  return x;
}

template <class Scalar>
void check_special_values() {
  using L = std::numeric_limits<Scalar>;
  CHECK(same_bits(tanh1(Scalar(0)), Scalar(0)));
  CHECK(same_bits(tanh1(-Scalar(0)), -Scalar(0)));
  CHECK(tanh1(L::infinity()) == Scalar(1));
  CHECK(tanh1(-L::infinity()) == Scalar(-1));
  CHECK(tanh1(L::max()) == Scalar(1));
  CHECK(tanh1(-L::max()) == Scalar(-1));
  CHECK(std::isnan(tanh1(L::quiet_NaN())));
  CHECK(std::isnan(tanh1(-L::quiet_NaN())));
  // Tiny and subnormal inputs: tanh(x) == x exactly.
  for (Scalar t : {L::denorm_min(), L::min() / 8, L::min(), Scalar(1e-30), L::epsilon() / 4}) {
    CHECK(tanh1(t) == t);
    CHECK(tanh1(-t) == -t);
  }
  // Saturation to exactly +-1, and monotone up to it.
  const Scalar sat = std::is_same_v<Scalar, double> ? Scalar(19.5) : Scalar(9.1);
  for (Scalar x : {sat, Scalar(25), Scalar(50), Scalar(1e3), Scalar(1e30)}) {
    CHECK(tanh1(x) == Scalar(1));
    CHECK(tanh1(-x) == Scalar(-1));
  }
  // Finite for every finite input, |tanh| <= 1.
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> ex(-200, 200);
  std::uniform_real_distribution<double> m(-1.0, 1.0);
  for (int i = 0; i < 10000; ++i) {
    const Scalar x = static_cast<Scalar>(std::ldexp(m(rng), ex(rng) % (L::max_exponent - 1)));
    const Scalar y = tanh1(x);
    REQUIRE(std::isfinite(y));
    REQUIRE(std::fabs(y) <= Scalar(1));
  }
}

template <class Scalar>
void check_odd_and_deterministic() {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-12.0, 12.0);
  const Eigen::Index n = 1037;  // not a multiple of any packet size
  std::vector<Scalar> x(static_cast<std::size_t>(n) + 1);
  for (auto& v : x) v = static_cast<Scalar>(u(rng));
  std::vector<Scalar> batch = x, neg = x, shifted = x;
  for (auto& v : neg) v = -v;
  pgnn::tanh_inplace(batch.data(), n);
  pgnn::tanh_inplace(neg.data(), n);
  pgnn::tanh_inplace(shifted.data() + 1, n);  // misaligned, different tail
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    REQUIRE(same_bits(batch[k], tanh1(x[k])));
    REQUIRE(same_bits(neg[k], static_cast<Scalar>(-batch[k])));
    REQUIRE(same_bits(shifted[k + 1], tanh1(x[k + 1])));
  }
  // Every length 0..40 of the same data gives the same per-element bits.
  for (Eigen::Index len = 0; len <= 40; ++len) {
    std::vector<Scalar> y(x.begin(), x.begin() + len);
    pgnn::tanh_inplace(y.data(), len);
    for (Eigen::Index i = 0; i < len; ++i) REQUIRE(same_bits(y[static_cast<std::size_t>(i)], batch[static_cast<std::size_t>(i)]));
  }
}

}  // namespace

TEST_CASE("tanh double: error against long double reference", "[tanh]") {
  const auto st = measure<double>();
  INFO("double max error " << st.max_ulp << " ulp at x = " << st.worst_x << ", max relative " << st.max_rel);
  WARN("double: max " << st.max_ulp << " ulp (at x = " << st.worst_x << "), max relative " << st.max_rel);
  CHECK(st.max_ulp <= 2.0);
  CHECK(st.max_rel <= 5e-16);
}

TEST_CASE("tanh float: error against double reference", "[tanh]") {
  const auto st = measure<float>();
  INFO("float max error " << st.max_ulp << " ulp at x = " << st.worst_x << ", max relative " << st.max_rel);
  WARN("float: max " << st.max_ulp << " ulp (at x = " << st.worst_x << "), max relative " << st.max_rel);
  CHECK(st.max_ulp <= 2.0);
  CHECK(st.max_rel <= 2e-7);
}

TEST_CASE("tanh special values", "[tanh]") {
  check_special_values<double>();
  check_special_values<float>();
}

TEST_CASE("tanh is exactly odd and per-element deterministic", "[tanh]") {
  check_odd_and_deterministic<double>();
  check_odd_and_deterministic<float>();
}

TEST_CASE("tanh Eigen overload: fixed-size, dynamic, Map, blocks, no allocation", "[tanh]") {
  Eigen::Matrix<double, 30, 1> v = Eigen::Matrix<double, 30, 1>::LinSpaced(-4.0, 4.0);
  const Eigen::Matrix<double, 30, 1> v0 = v;
  Eigen::MatrixXd m = Eigen::MatrixXd::Random(30, 256) * 3.0;
  const Eigen::MatrixXd m0 = m;
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rm = Eigen::MatrixXf::Random(7, 9) * 3.0f;
  const auto rm0 = rm;
  Eigen::MatrixXd blk = m0;
  Eigen::MatrixXd strided = m0;

  const long before = g_allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);
  pgnn::tanh_inplace(v);
  pgnn::tanh_inplace(m);
  pgnn::tanh_inplace(rm);
  pgnn::tanh_inplace(blk.block(3, 5, 11, 13));                     // outer stride != rows
  pgnn::tanh_inplace(strided.row(4));                              // inner stride != 1
  pgnn::tanh_inplace(Eigen::Map<Eigen::VectorXd>(blk.data(), 2));  // rvalue Map
  Eigen::internal::set_is_malloc_allowed(true);
  const long after = g_allocations.load();
  CHECK(after == before);
  CHECK(g_eigen_assert_failures.load() == 0);

  for (Eigen::Index i = 0; i < 30; ++i) CHECK(same_bits(v(i), tanh1(v0(i))));
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i) REQUIRE(same_bits(m(i, j), tanh1(m0(i, j))));
  for (Eigen::Index i = 0; i < rm.rows(); ++i)
    for (Eigen::Index j = 0; j < rm.cols(); ++j) REQUIRE(same_bits(rm(i, j), tanh1(rm0(i, j))));
  for (Eigen::Index j = 0; j < blk.cols(); ++j) {
    for (Eigen::Index i = 0; i < blk.rows(); ++i) {
      const bool in_block = i >= 3 && i < 14 && j >= 5 && j < 18;
      const bool in_map = j == 0 && i < 2;
      REQUIRE(same_bits(blk(i, j), in_block || in_map ? tanh1(m0(i, j)) : m0(i, j)));
      const bool in_row = i == 4;
      REQUIRE(same_bits(strided(i, j), in_row ? tanh1(m0(i, j)) : m0(i, j)));
    }
  }
}
