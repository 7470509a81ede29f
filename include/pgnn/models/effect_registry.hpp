#pragma once
// The user-defined effect kinds a program knows. A model file stores a user effect by name and
// parameters only; loading it needs the same definition, looked up here by name:
//
//   EffectRegistryd reg;
//   auto drag = reg.add({"quadratic_drag", {}, {"c_d"}, [](double, double qd, double, const auto&, auto&, double* out) {
//     out[0] = qd * std::abs(qd); }});
//   model.add_effect(make_user_effect(drag));       // or discovery::user_candidate(drag, grid)
//   auto ff = load_model<LinearAxisModeld>("model.json", reg);
#include <memory>
#include <string>
#include <vector>

#include "../error.hpp"
#include "effects.hpp"

namespace pgnn {

template <class S>
class EffectRegistry {
public:
  using Definition = std::shared_ptr<const UserEffect<S>>;

  // Registers a definition and returns the shared handle effects hold. Throws pgnn::Error for an
  // invalid definition or a name that is already registered.
  Definition add(UserEffect<S> def) {
    def.validate_definition();
    if (find(def.name)) PGNN_THROW("EffectRegistry: user effect '" + def.name + "' is already registered");
    defs_.push_back(std::make_shared<const UserEffect<S>>(std::move(def)));
    return defs_.back();
  }

  // The definition named `name`, or nullptr.
  Definition find(const std::string& name) const noexcept {
    for (const auto& d : defs_)
      if (d->name == name) return d;
    return nullptr;
  }

  // An effect of the registered kind `name` with parameters p.
  Effect<S> make(const std::string& name, std::array<S, kMaxEffectParameters> p = {}) const {
    Definition d = find(name);
    if (!d) PGNN_THROW("EffectRegistry: no user effect '" + name + "' (registered: " + names_text() + ")");
    Effect<S> e = make_user_effect(d, p);
    e.validate("EffectRegistry::make");
    return e;
  }

  std::vector<std::string> names() const {
    std::vector<std::string> n;
    for (const auto& d : defs_) n.push_back(d->name);
    return n;
  }
  // "a, b" or "none", for error messages.
  std::string names_text() const {
    std::string s;
    for (const auto& d : defs_) s += (s.empty() ? "" : ", ") + d->name;
    return s.empty() ? "none" : s;
  }
  bool empty() const noexcept { return defs_.empty(); }

private:
  std::vector<Definition> defs_;
};

using EffectRegistryd = EffectRegistry<double>;
using EffectRegistryf = EffectRegistry<float>;

}  // namespace pgnn
