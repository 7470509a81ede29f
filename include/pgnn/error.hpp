#pragma once
// The one exception type of pgnn's non-real-time API. Messages say where (file, line, column or
// field) and what was expected. The real-time path never throws.
//
// PGNN_THROW lets every header compile with -fno-exceptions (real-time builds): there, an error
// in set-up code prints its message and aborts; the real-time path itself raises nothing.
#include <stdexcept>
#include <string>

#if defined(__cpp_exceptions) || defined(__EXCEPTIONS)
#define PGNN_THROW(msg) throw ::pgnn::Error(msg)
#else
#include <cstdio>
#include <cstdlib>
#define PGNN_THROW(msg) (std::fprintf(stderr, "pgnn: fatal: %s\n", std::string(msg).c_str()), std::abort())
#endif

namespace pgnn {

class Error : public std::runtime_error {
public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace pgnn
