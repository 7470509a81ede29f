#pragma once
// The one table of physical models of the `pgnn` tool, used by fit, eval and discover.
// An entry gives the user-facing name(s), the model file's kind, which model options apply, how
// to make the base model from them, its initial guess and its structurally free parameters.
//
//   const int rc = with_model(o.model, [&](auto entry) {
//     using E = decltype(entry);
//     using Base = typename E::Base;
//     AugmentedModel<Base> model(E::make(o.model_options));
//     VectorX<double> z0 = E::initial_guess();
//     ...
//   });
// with_model accepts a user-facing name ("roll-axis") or the file kind ("roll_axis").
// To add a model: write an entry like the two below and append it to ModelTable.
#include <pgnn/error.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/types.hpp>

#include <string>
#include <tuple>
#include <vector>

#include "args.hpp"

namespace pgnn::cli {

// The model options of the command line (each entry says which of them apply).
struct ModelOptions {
  double phi_deg = 0.0;  // --phi
  double v_eps = 0.0;    // --v-eps
};

struct LinearAxisEntry {
  using Base = LinearAxisModel<double>;
  static constexpr const char* kName = "linear-axis";
  static std::vector<std::string> spellings() { return {"linear-axis", "linear_axis"}; }
  static const char* formula() { return "u = M qdd + Fv qd + Fc sgn(qd) + offset   (parameters M, Fv, Fc, offset)"; }
  static std::vector<std::string> options() { return {"--v-eps"}; }
  static constexpr bool kAngular = false;  // any position unit (m or rad)
  static Base make(const ModelOptions& o) {
    Base b;
    b.v_eps = o.v_eps;
    return b;
  }
  // Linear in its parameters: the fit does not depend on the start.
  static VectorX<double> initial_guess() { return VectorX<double>::Zero(Base::kLinear); }
  static std::vector<int> structurally_free() { return {}; }
};

struct RollAxisEntry {
  using Base = RollAxisModel<double>;
  static constexpr const char* kName = "roll-axis";
  static std::vector<std::string> spellings() { return {"roll-axis", "roll_axis"}; }
  static const char* formula() {
    return "u = (m (y^2+z^2) + J_xx) qdd + m g (y cos q - z sin q) cos phi + d qd   (parameters m, J_xx, d, y, z)";
  }
  static std::vector<std::string> options() { return {"--phi"}; }
  static constexpr bool kAngular = true;  // q is an angle: rad or deg
  static Base make(const ModelOptions& o) {
    Base b;
    b.set_phi(o.phi_deg * 3.14159265358979323846 / 180.0);
    return b;
  }
  static VectorX<double> initial_guess() { return Base::initial_guess(); }
  static std::vector<int> structurally_free() { return {0}; }  // m: f depends on M, m y, m z only
};

using ModelTable = std::tuple<LinearAxisEntry, RollAxisEntry>;

namespace detail {
template <class E>
bool spelled(const std::string& name) {
  if (name == E::Base::kKind) return true;
  for (const auto& s : E::spellings())
    if (s == name) return true;
  return false;
}
template <std::size_t I = 0>
std::string model_name_of(const std::string& name) {
  if constexpr (I == std::tuple_size_v<ModelTable>) {
    return {};
  } else {
    using E = std::tuple_element_t<I, ModelTable>;
    return spelled<E>(name) ? std::string(E::kName) : model_name_of<I + 1>(name);
  }
}
}  // namespace detail

// The canonical name of a model given by any spelling or kind; empty if there is none.
inline std::string canonical_model_name(const std::string& name) { return detail::model_name_of(name); }

// "linear-axis|roll-axis"
inline std::string model_names() {
  std::string s;
  std::apply([&](auto... e) { ((s += (s.empty() ? "" : "|") + std::string(decltype(e)::kName)), ...); }, ModelTable{});
  return s;
}

// Calls f(entry) for the model named `name` (a spelling or a kind); throws Error if there is none.
template <class F, std::size_t I = 0>
int with_model(const std::string& name, F&& f) {
  if constexpr (I == std::tuple_size_v<ModelTable>) {
    throw Error("unknown physical model " + quote_arg(name) + ": expected one of " + model_names());
  } else {
    using E = std::tuple_element_t<I, ModelTable>;
    if (detail::spelled<E>(name)) return f(E{});
    return with_model<F, I + 1>(name, std::forward<F>(f));
  }
}

// Help text: one line per model.
inline std::string model_help() {
  std::string s;
  std::apply([&](auto... e) { ((s += "  " + std::string(decltype(e)::kName) + ": " + decltype(e)::formula() + "\n"), ...); },
             ModelTable{});
  return s;
}

// --model NAME: any spelling is accepted and stored as the canonical name.
inline void add_model_option(ArgParser& p, std::string* target, const std::string& help) {
  p.add("--model", model_names(), help + " (default: " + *target + ")", [&p, target](const std::string& v) {
    const std::string c = canonical_model_name(v);
    if (c.empty()) p.bad("--model", "expected one of " + model_names() + ", got " + quote_arg(v));
    *target = c;
  });
}

// The model options that do not apply to the chosen model are usage errors.
inline void check_model_options(const ArgParser& p, const std::string& model) {
  with_model(model, [&](auto entry) {
    using E = decltype(entry);
    const std::vector<std::string> own = E::options();
    for (const char* opt : {"--phi", "--v-eps"}) {
      bool applies = false;
      for (const auto& s : own) applies = applies || s == opt;
      if (p.given(opt) && !applies) {
        std::string users;
        std::apply(
            [&](auto... x) {
              auto add = [&](auto y) {
                for (const auto& s : decltype(y)::options())
                  if (s == opt) users += (users.empty() ? "" : ", ") + std::string(decltype(y)::kName);
              };
              (add(x), ...);
            },
            ModelTable{});
        p.bad(opt, "goes with --model " + users + " only");
      }
    }
    return 0;
  });
}

// NAME=VALUE,... over the model's parameter names; entries not named keep their value in z.
inline void parse_initial(const ArgParser& p, const std::string& option, const std::string& text,
                          const std::vector<std::string>& names, const std::vector<bool>& nonnegative, VectorX<double>& z) {
  if (text.empty()) return;
  for (const std::string& item : split_list(text)) {
    const std::size_t eq = item.find('=');
    double v = 0;
    if (eq == std::string::npos || !parse_double(item.substr(eq + 1), v))
      p.bad(option, "expected NAME=VALUE items separated by commas, got " + quote_arg(item));
    const std::string name = item.substr(0, eq);
    std::size_t i = 0;
    while (i < names.size() && names[i] != name) ++i;
    if (i == names.size()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
      p.bad(option, "unknown parameter " + quote_arg(name) + " (this model has: " + list + ")");
    }
    if (nonnegative[i] && v < 0) p.bad(option, "parameter " + name + " must be >= 0, got " + quote_arg(item));
    z(Index(i)) = v;
  }
}

}  // namespace pgnn::cli
