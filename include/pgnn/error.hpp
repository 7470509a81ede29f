#pragma once
// The one exception type of pgnn's non-real-time API. Messages say where (file, line, column or
// field) and what was expected. The real-time path never throws.
#include <stdexcept>
#include <string>

namespace pgnn {

class Error : public std::runtime_error {
public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace pgnn
