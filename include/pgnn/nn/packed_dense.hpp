#pragma once
// Dense tanh layers for one sample at a time (the real-time evaluators FixedMlp and MlpEvaluator):
// weights stored column-major with rows padded to whole SIMD packets of the tanh kernel, the
// output packets kept in registers, and tanh applied there by the kernel of tanh.hpp.
#include "../detail/gcc_diagnostics.hpp"
#include "../types.hpp"
#include "tanh.hpp"

PGNN_GCC_PR105593_BEGIN  // see detail/gcc_diagnostics.hpp

    namespace pgnn {
  namespace detail {

  // One dense tanh layer on SIMD packets, for the one-sample (real-time) evaluators:
  //   h[0 .. NP*P) = tanh(W x + b),  W column-major with column stride ld (>= NP*P), in columns.
  // The NP output packets stay in registers, with K independent accumulator sets over the columns
  // to hide the FMA latency, and go through detail::tanh_packet, the kernel of tanh_inplace (the
  // same per element, so training and real time share it bit for bit). P is the tanh kernel's
  // packet size (1 where Eigen does not vectorise it: then this is plain scalar code).
  template <class S, int NP>
  EIGEN_STRONG_INLINE void dense_tanh(const S* W, Index ld, const S* b, const S* x, Index in, S* h) noexcept {
    using namespace Eigen::internal;
    using Packet = typename TanhPacket<S>::type;
    constexpr int P = TanhPacket<S>::size;
    constexpr int K = NP >= 8 ? 1 : (NP >= 4 ? 2 : 4);
    Packet acc[K][NP];
    for (int i = 0; i < NP; ++i) acc[0][i] = ploadu<Packet>(b + i * P);
    for (int k = 1; k < K; ++k)
      for (int i = 0; i < NP; ++i) acc[k][i] = pset1<Packet>(S(0));
    Index j = 0;
    for (; j + K <= in; j += K) {
      for (int k = 0; k < K; ++k) {
        const Packet xj = pset1<Packet>(x[j + k]);
        const S* col = W + (j + k) * ld;
        for (int i = 0; i < NP; ++i) acc[k][i] = pmadd(ploadu<Packet>(col + i * P), xj, acc[k][i]);
      }
    }
    for (; j < in; ++j) {
      const Packet xj = pset1<Packet>(x[j]);
      const S* col = W + j * ld;
      for (int i = 0; i < NP; ++i) acc[0][i] = pmadd(ploadu<Packet>(col + i * P), xj, acc[0][i]);
    }
    for (int i = 0; i < NP; ++i) {
      Packet a = acc[0][i];
      if constexpr (K >= 2) a = padd(a, acc[1][i]);
      if constexpr (K >= 4) a = padd(a, padd(acc[2][i], acc[3][i]));
      pstoreu(h + i * P, tanh_packet<S>(a));
    }
  }

  // sum_i w[i] h[i] over NP whole packets.
  template <class S, int NP>
  EIGEN_STRONG_INLINE S dense_dot(const S* w, const S* h) noexcept {
    using namespace Eigen::internal;
    using Packet = typename TanhPacket<S>::type;
    constexpr int P = TanhPacket<S>::size;
    Packet a = pmul(ploadu<Packet>(w), ploadu<Packet>(h));
    Packet c = pset1<Packet>(S(0));
    for (int i = 1; i < NP; ++i) {
      if (i % 2) c = pmadd(ploadu<Packet>(w + i * P), ploadu<Packet>(h + i * P), c);
      else a = pmadd(ploadu<Packet>(w + i * P), ploadu<Packet>(h + i * P), a);
    }
    return predux(padd(a, c));
  }

  // Run-time number of packets: chunks of at most 4 packets.
  template <class S>
  inline void dense_tanh_any(const S* W, Index ld, const S* b, const S* x, Index in, S* h, int np) noexcept {
    constexpr int P = TanhPacket<S>::size;
    for (int c = 0; c < np;) {
      const int n = np - c >= 4 ? 4 : np - c;
      const Index o = Index(c) * P;
      switch (n) {
        case 4:
          dense_tanh<S, 4>(W + o, ld, b + o, x, in, h + o);
          break;
        case 3:
          dense_tanh<S, 3>(W + o, ld, b + o, x, in, h + o);
          break;
        case 2:
          dense_tanh<S, 2>(W + o, ld, b + o, x, in, h + o);
          break;
        default:
          dense_tanh<S, 1>(W + o, ld, b + o, x, in, h + o);
          break;
      }
      c += n;
    }
  }

  }  // namespace detail

}  // namespace pgnn

PGNN_GCC_PR105593_END
