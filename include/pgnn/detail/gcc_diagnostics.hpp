#pragma once
// The one place that silences GCC 12's false (maybe-)uninitialized report inside its own AVX-512
// intrinsics (_mm512_undefined_pd and friends, GCC PR 105593), which fires wherever pgnn's packet
// kernels are inlined with -march=native. Wrap a header's body in
//   PGNN_GCC_PR105593_BEGIN ... PGNN_GCC_PR105593_END
// Clang and other compilers do not warn, so the macros are empty there.
#if defined(__GNUC__) && !defined(__clang__)
#define PGNN_GCC_PR105593_BEGIN                                 \
  _Pragma("GCC diagnostic push")                                \
  _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"")   \
  _Pragma("GCC diagnostic ignored \"-Wuninitialized\"")
#define PGNN_GCC_PR105593_END _Pragma("GCC diagnostic pop")
#else
#define PGNN_GCC_PR105593_BEGIN
#define PGNN_GCC_PR105593_END
#endif
