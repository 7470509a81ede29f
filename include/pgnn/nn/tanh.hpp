#pragma once
// The one tanh kernel of pgnn. Training (batches of 30x256) and real-time evaluation (one 30-vector
// at 500 Hz+) both call it, so tanh of the same argument is the same bits in both; the network
// outputs still differ by rounding (summation order, standardisation: docs/realtime_and_loaders.md). Eigen 3.4 vectorises
// tanh only for float (and only with EIGEN_FAST_MATH), so this is a Cephes-style kernel on Eigen's
// packet math, vectorised for float and double:
//   |x| <  0.625: x + x*s*P(s)/Q(s), s = x*x          (odd rational, no cancellation near 0)
//   |x| >= 0.625: sign(x) * (1 - 2/(exp(2|x|) + 1))   (|x| clamped so exp cannot overflow)
// For double both branches end in one shared division (selected before it). exp is pgnn's own
// (detail::exp2x_plus_one): a polynomial, no division, and 2^n made from the bits of n plus a
// shifter, which is valid because the argument is bounded ([0, 44] double, [0, 20] float); Eigen's
// pexp spends a floor, a division (double) and a general ldexp there.
// Every element, including the tail of an array, goes through the same packet code (the tail is
// an overlapping last packet, or a zero-padded stack packet if n is below the packet size), so
// the result of an element never depends on n or its position.
// Properties: no heap allocation, finite for finite input, exactly +-1 for large |x|, tanh(+-0) =
// +-0, tanh(-x) == -tanh(x) bit for bit, NaN in -> NaN out. Measured error against a long-double
// reference (tests/test_tanh.cpp): max 1.33 ulp (2.7e-16 relative) for double, 1.32 ulp (1.4e-7)
// for float. Vectorised only if Eigen offers packet exp, div and compare for Scalar (SSE/AVX/
// AVX-512); otherwise the same code runs on scalars.
// Note: bit-identical results hold within one binary; different compile flags (SSE/AVX/FMA) may
// give results differing in the last bit.
#include "../detail/gcc_diagnostics.hpp"
#include <Eigen/Core>

#include <cstdint>
#include <cstring>
#include <type_traits>

#if defined(__SSE2__) || defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#endif

PGNN_GCC_PR105593_BEGIN  // see detail/gcc_diagnostics.hpp

    namespace pgnn {
  namespace detail {

  template <class Scalar>
  struct TanhConstants;

  // Cephes tanh.c (double).
  template <>
  struct TanhConstants<double> {
    static constexpr double p0 = -9.64399179425052238628e-1;
    static constexpr double p1 = -9.92877231001918586564e1;
    static constexpr double p2 = -1.61468768441708447952e3;
    static constexpr double q0 = 1.12811678491632931402e2;
    static constexpr double q1 = 2.23548839060100448583e3;
    static constexpr double q2 = 4.84406305325125486048e3;
    // 1 - tanh(x) < 2^-54 for x > 19.1, so 1 - 2/(exp(44)+1) rounds to exactly 1.
    static constexpr double clamp = 22.0;
  };

  // Cephes tanhf.c (float): odd polynomial, no division on the small branch.
  template <>
  struct TanhConstants<float> {
    static constexpr float c0 = -5.70498872745e-3f;
    static constexpr float c1 = 2.06390887954e-2f;
    static constexpr float c2 = -5.37397155531e-2f;
    static constexpr float c3 = 1.33314422036e-1f;
    static constexpr float c4 = -3.33332819422e-1f;
    // 1 - tanh(x) < 2^-25 for x > 9.02, so 1 - 2/(exp(20)+1) rounds to exactly 1.
    static constexpr float clamp = 10.0f;
  };

  // The full packet if Eigen vectorises what the kernel needs for Scalar, else the scalar itself.
  // (A specialisation, not std::conditional: passing an intrinsic type such as __m128d through a
  // standard template drops its attributes, which GCC warns about.)
  template <class Scalar>
  constexpr bool tanh_vectorised() {
    using T = Eigen::internal::packet_traits<Scalar>;
    return T::Vectorizable && T::HasExp && T::HasDiv && T::HasCmp && T::HasAbs && T::HasMin;
  }

  template <class Scalar, bool Vectorised = tanh_vectorised<Scalar>()>
  struct TanhPacket {
    using type = typename Eigen::internal::packet_traits<Scalar>::type;
    static constexpr int size = Eigen::internal::packet_traits<Scalar>::size;
  };

  template <class Scalar>
  struct TanhPacket<Scalar, false> {
    using type = Scalar;
    static constexpr int size = 1;
  };

  // 2^n for an integer n in [0, 64], given t = n + ExpShifter<Scalar>::value: the low bits of t's
  // mantissa hold n + bias, so shifting t's bits left by the mantissa width (52 for double, 23 for
  // float) gives 2^n exactly. One integer shift where the instruction set has it, Eigen's pldexp
  // elsewhere.
  template <class Scalar>
  struct ExpShifter;
  template <>
  struct ExpShifter<double> {
    static constexpr double value = 6755399441055744.0 + 1023.0;  // 1.5 * 2^52 + bias
  };
  template <>
  struct ExpShifter<float> {
    static constexpr float value = 12582912.0f + 127.0f;  // 1.5 * 2^23 + bias
  };

  template <class Packet>
  EIGEN_STRONG_INLINE Packet pow2_of(const Packet& /*t*/, const Packet& n) {
    using namespace Eigen::internal;
    return pldexp(pset1<Packet>(typename unpacket_traits<Packet>::type(1)), n);
  }
  EIGEN_STRONG_INLINE double pow2_of(double t, double /*n*/) {
    std::uint64_t b;
    std::memcpy(&b, &t, sizeof b);
    b <<= 52;
    double s;
    std::memcpy(&s, &b, sizeof s);
    return s;
  }
  EIGEN_STRONG_INLINE float pow2_of(float t, float /*n*/) {
    std::uint32_t b;
    std::memcpy(&b, &t, sizeof b);
    b <<= 23;
    float s;
    std::memcpy(&s, &b, sizeof s);
    return s;
  }
#if defined(__SSE2__)
  EIGEN_STRONG_INLINE __m128d pow2_of(__m128d t, __m128d /*n*/) {
    return _mm_castsi128_pd(_mm_slli_epi64(_mm_castpd_si128(t), 52));
  }
  EIGEN_STRONG_INLINE __m128 pow2_of(__m128 t, __m128 /*n*/) { return _mm_castsi128_ps(_mm_slli_epi32(_mm_castps_si128(t), 23)); }
#endif
#if defined(__AVX2__)
  EIGEN_STRONG_INLINE __m256d pow2_of(__m256d t, __m256d /*n*/) {
    return _mm256_castsi256_pd(_mm256_slli_epi64(_mm256_castpd_si256(t), 52));
  }
  EIGEN_STRONG_INLINE __m256 pow2_of(__m256 t, __m256 /*n*/) {
    return _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_castps_si256(t), 23));
  }
#endif
#if defined(__AVX512F__)
  EIGEN_STRONG_INLINE __m512d pow2_of(__m512d t, __m512d /*n*/) {
    return _mm512_castsi512_pd(_mm512_slli_epi64(_mm512_castpd_si512(t), 52));
  }
  EIGEN_STRONG_INLINE __m512 pow2_of(__m512 t, __m512 /*n*/) {
    return _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_castps_si512(t), 23));
  }
#endif

  // exp(2a) + 1 for a in [0, 22] (double; the tanh kernel's |x|, clamped): n = rint(2a log2 e) (an
  // instruction, not an add-subtract trick, so -ffast-math cannot fold it away), two-constant
  // Cody-Waite reduction r = 2a - n ln2 (|r| <= ln2/2; n*C1 is exact), the Taylor series of e^r to
  // r^13 (truncation < 5e-18) evaluated as 1 + (r + r^2 q(r)) so the leading 1 is added last, and
  // finally 2^n e^r + 1 in one fused multiply-add. No division; e^(2a) has a max error of about
  // 1 ulp.
  template <class Packet>
  EIGEN_STRONG_INLINE Packet exp2x_plus_one(const Packet& a, double) {
    using namespace Eigen::internal;
    auto c = [](double v) { return pset1<Packet>(v); };
    const Packet n = print(pmul(a, c(2.0 * 1.4426950408889634074)));
    const Packet t = padd(n, c(ExpShifter<double>::value));
    Packet r = pmadd(n, c(-0.693145751953125), padd(a, a));
    r = pmadd(n, c(-1.42860682030941723212e-6), r);
    const Packet r2 = pmul(r, r), r4 = pmul(r2, r2);
    // q(r) = 1/2! + r/3! + ... + r^11/13!, Estrin in r^2 and r^4.
    const Packet a1 = pmadd(r, c(1.0 / 6), c(1.0 / 2));
    const Packet a2 = pmadd(r, c(1.0 / 120), c(1.0 / 24));
    const Packet a3 = pmadd(r, c(1.0 / 5040), c(1.0 / 720));
    const Packet a4 = pmadd(r, c(1.0 / 362880), c(1.0 / 40320));
    const Packet a5 = pmadd(r, c(1.0 / 39916800), c(1.0 / 3628800));
    const Packet a6 = pmadd(r, c(1.0 / 6227020800.0), c(1.0 / 479001600));
    const Packet b1 = pmadd(r2, a2, a1), b2 = pmadd(r2, a4, a3), b3 = pmadd(r2, a6, a5);
    const Packet q = pmadd(r4, pmadd(r4, b3, b2), b1);
    const Packet p = padd(c(1.0), pmadd(r2, q, r));
    return pmadd(p, pow2_of(t, n), c(1.0));
  }

  // exp(2a) + 1 for float a in [0, 10], the same way: Cephes' two-constant ln 2, Taylor to r^7
  // (truncation < 6e-9).
  template <class Packet>
  EIGEN_STRONG_INLINE Packet exp2x_plus_one(const Packet& a, float) {
    using namespace Eigen::internal;
    auto c = [](float v) { return pset1<Packet>(v); };
    const Packet n = print(pmul(a, c(2.0f * 1.44269504088896341f)));
    const Packet t = padd(n, c(ExpShifter<float>::value));
    Packet r = pmadd(n, c(-0.693359375f), padd(a, a));
    r = pmadd(n, c(2.12194440e-4f), r);
    const Packet r2 = pmul(r, r);
    // q(r) = 1/2! + r/3! + ... + r^5/7!
    const Packet a1 = pmadd(r, c(1.0f / 6), c(1.0f / 2));
    const Packet a2 = pmadd(r, c(1.0f / 120), c(1.0f / 24));
    const Packet a3 = pmadd(r, c(1.0f / 5040), c(1.0f / 720));
    const Packet q = pmadd(r2, pmadd(r2, a3, a2), a1);
    const Packet p = padd(c(1.0f), pmadd(r2, q, r));
    return pmadd(p, pow2_of(t, n), c(1.0f));
  }

  // |tanh| of ax = |x| (not NaN). Large branch: |x| clamped so exp cannot overflow; the small
  // branch may see s = inf for large |x| but the select discards it.
  template <class Packet>
  EIGEN_STRONG_INLINE Packet tanh_abs(const Packet& ax, double) {
    using namespace Eigen::internal;
    using C = TanhConstants<double>;
    const Packet s = pmul(ax, ax);
    const Packet p = pmadd(pmadd(pset1<Packet>(C::p0), s, pset1<Packet>(C::p1)), s, pset1<Packet>(C::p2));
    const Packet q = pmadd(pmadd(padd(s, pset1<Packet>(C::q0)), s, pset1<Packet>(C::q1)), s, pset1<Packet>(C::q2));
    const Packet e1 = exp2x_plus_one(pmin(ax, pset1<Packet>(C::clamp)), double());
    // Both branches are base + num/den; selecting before the division saves one division.
    const Packet small = pcmp_lt(ax, pset1<Packet>(0.625));
    const Packet base = pselect(small, ax, pset1<Packet>(1.0));
    const Packet num = pselect(small, pmul(pmul(ax, s), p), pset1<Packet>(-2.0));
    const Packet den = pselect(small, q, e1);
    return padd(base, pdiv(num, den));
  }

  template <class Packet>
  EIGEN_STRONG_INLINE Packet tanh_abs(const Packet& ax, float) {
    using namespace Eigen::internal;
    using C = TanhConstants<float>;
    const Packet s = pmul(ax, ax);
    Packet r = pmadd(pset1<Packet>(C::c0), s, pset1<Packet>(C::c1));
    r = pmadd(r, s, pset1<Packet>(C::c2));
    r = pmadd(r, s, pset1<Packet>(C::c3));
    r = pmadd(r, s, pset1<Packet>(C::c4));
    const Packet small = pmadd(pmul(r, s), ax, ax);
    const Packet e1 = exp2x_plus_one(pmin(ax, pset1<Packet>(C::clamp)), float());
    const Packet large = psub(pset1<Packet>(1.0f), pdiv(pset1<Packet>(2.0f), e1));
    return pselect(pcmp_lt(ax, pset1<Packet>(0.625f)), small, large);
  }

  template <class Scalar, class Packet>
  EIGEN_STRONG_INLINE Packet tanh_packet(const Packet& x) {
    using namespace Eigen::internal;
    // Work on |x| and put the sign bit of x back at the end: oddness is exact and tanh(-0) = -0
    // (x + x*s*r evaluated on -0 would give +0).
    const Packet ax = pabs(x);
    const Packet r = pxor(tanh_abs(ax, Scalar()), pxor(x, ax));
    // NaN in -> the same NaN out (pmin's NaN handling differs between instruction sets).
    return pselect(pcmp_eq(x, x), r, x);
  }

  }  // namespace detail

  /// tanh of x[0..n) in place. Noexcept, no allocation, real-time safe. x may be unaligned.
  template <class Scalar>
  void tanh_inplace(Scalar * x, Eigen::Index n) noexcept {
    static_assert(std::is_same_v<Scalar, double> || std::is_same_v<Scalar, float>,
                  "pgnn::tanh_inplace supports float and double");
    using namespace Eigen::internal;
    using Packet = typename detail::TanhPacket<Scalar>::type;
    constexpr Eigen::Index P = detail::TanhPacket<Scalar>::size;
    if (n >= P) {
      // The tail is the last full packet, overlapping the main loop: load it before the loop
      // overwrites the overlap, store it last (the overlap gets the same bits twice).
      const Packet last = detail::tanh_packet<Scalar>(ploadu<Packet>(x + n - P));
      for (Eigen::Index i = 0; i + P < n; i += P) {
        pstoreu(x + i, detail::tanh_packet<Scalar>(ploadu<Packet>(x + i)));
      }
      pstoreu(x + n - P, last);
    } else if (n > 0) {
      // Short input: pad into one packet, so each element takes exactly the same path as above.
      Scalar buf[P] = {};
      const auto m = static_cast<std::size_t>(n);
      std::memcpy(buf, x, m * sizeof(Scalar));
      pstoreu(buf, detail::tanh_packet<Scalar>(ploadu<Packet>(buf)));
      std::memcpy(x, buf, m * sizeof(Scalar));
    }
  }

  /// tanh in place of a writable Eigen object with direct access: fixed-size or dynamic matrices and
  /// arrays, Maps, Blocks, Refs. Contiguous storage is one kernel call; an outer stride (e.g. a block
  /// of a matrix) is one call per inner vector; an inner stride is gathered through a stack buffer.
  template <class Derived>
  void tanh_inplace(Eigen::DenseBase<Derived> & x) noexcept {
    using Scalar = typename Derived::Scalar;
    static_assert((Eigen::internal::traits<Derived>::Flags & Eigen::DirectAccessBit) != 0,
                  "pgnn::tanh_inplace needs an Eigen object with direct memory access");
    static_assert((Eigen::internal::traits<Derived>::Flags & Eigen::LvalueBit) != 0,
                  "pgnn::tanh_inplace needs a writable Eigen object");
    Derived& d = x.derived();
    const Eigen::Index inner = d.innerSize();
    const Eigen::Index outer = d.outerSize();
    if (d.size() == 0) return;
    Scalar* data = d.data();
    if (d.innerStride() == 1) {
      if (outer == 1 || d.outerStride() == inner) {
        tanh_inplace(data, d.size());
      } else {
        for (Eigen::Index j = 0; j < outer; ++j) tanh_inplace(data + j * d.outerStride(), inner);
      }
      return;
    }
    constexpr Eigen::Index chunk = 64;
    Scalar buf[chunk];
    for (Eigen::Index j = 0; j < outer; ++j) {
      Scalar* col = data + j * d.outerStride();
      for (Eigen::Index i0 = 0; i0 < inner; i0 += chunk) {
        const Eigen::Index m = inner - i0 < chunk ? inner - i0 : chunk;
        for (Eigen::Index k = 0; k < m; ++k) buf[k] = col[(i0 + k) * d.innerStride()];
        tanh_inplace(buf, m);
        for (Eigen::Index k = 0; k < m; ++k) col[(i0 + k) * d.innerStride()] = buf[k];
      }
    }
  }

  /// Overload for temporaries that refer to storage: tanh_inplace(m.col(0)), tanh_inplace(Map(...)).
  template <class Derived>
  void tanh_inplace(Eigen::DenseBase<Derived> && x) noexcept {
    tanh_inplace(x);
  }

}  // namespace pgnn

PGNN_GCC_PR105593_END
