#pragma once
// The one place that silences GCC 12's false (maybe-)uninitialized report inside its own AVX-512
// intrinsics (_mm512_undefined_pd and friends, GCC PR 105593), which fires wherever pgnn's packet
// kernels are inlined with -march=native. Wrap a header's body in
//   PGNN_GCC_PR105593_BEGIN ... PGNN_GCC_PR105593_END
// A program whose own instantiations trip it (the report comes at the point of instantiation, the
// end of the file) uses PGNN_GCC_PR105593_FILE once, after its includes: the rest of the file.
// Clang and other compilers do not warn, so the macros are empty there.
#if defined(__GNUC__) && !defined(__clang__)
#define PGNN_GCC_PR105593_FILE \
  _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"") _Pragma("GCC diagnostic ignored \"-Wuninitialized\"")
#define PGNN_GCC_PR105593_BEGIN _Pragma("GCC diagnostic push") PGNN_GCC_PR105593_FILE
#define PGNN_GCC_PR105593_END _Pragma("GCC diagnostic pop")
#else
#define PGNN_GCC_PR105593_FILE
#define PGNN_GCC_PR105593_BEGIN
#define PGNN_GCC_PR105593_END
#endif
