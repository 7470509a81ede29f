#pragma once
// The model file: a trained feedforward as human-readable JSON. A round trip is bit-exact (numbers
// are written as shortest round-trip decimals). Loading validates every field and names the file,
// the field and what was expected.
//
// {"format": "pgnn-model", "format_version": 1, "pgnn_version": ..., "method": ...,
//  "sample_time": Ts, "lambda": ..., "op_subspace": "regressor|tangent",
//  "physical_model": {"kind": ..., "constants": {...},
//                     "effects": [{"name": ..., "user": true (user effects only), "parameters": {...}}]},
//  "zeta": {"names": [...], "values": [...]},
//  "zeta_physical": [...] (optional, the order of zeta: the physical fit used where the network is faded out),
//  "network": null | {"inputs": 4, "hidden": [30, 30], "activation": "tanh", "output_bias": false,
//              "layers": [{"weights": [n_l * n_{l-1}, column-major], "bias": [n_l]}], "output": [n_L]},
//  "standardization": {"mean": [4], "scale": [4]},
//  "envelope": {"q": [lo, hi], "qd": [lo, hi], "qdd": [lo, hi]},
//  "provenance": {"data_file": ..., "data_hash": ..., "options": ..., "pgnn_version": ...}}
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <system_error>
#include <string>
#include <vector>

#include "../feedforward/pgnn_feedforward.hpp"
#include "../models/effect_registry.hpp"
#include "../version.hpp"
#include "atomic_file.hpp"
#include "json.hpp"

namespace pgnn {

inline constexpr int kModelFormatVersion = 1;
// A 2 x 30 model file is about 30 KB; 8 MiB holds networks of some 350,000 parameters. The limits
// keep a corrupt or hostile file from taking more than a few hundred MB while it is parsed.
inline constexpr json::Limits kModelFileLimits{std::size_t(8) << 20, std::size_t(1) << 20};
// Default relative tolerance between the sample time of the model and that of the controller or
// log: 1e-3 accepts a log whose median step is 0.99998 ms for a model trained at 1.00001 ms, and
// still refuses every real change of rate.
inline constexpr double kSampleTimeRelTol = 1e-3;

// FNV-1a 64-bit hash, hex: identifies the data a model was trained on.
inline std::string fnv1a_hex(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  static const char* d = "0123456789abcdef";
  std::string s(16, '0');
  for (int i = 15; i >= 0; --i, h >>= 4) s[std::size_t(i)] = d[h & 15];
  return s;
}

namespace detail {
template <class Derived>
json::Value to_array(const Eigen::DenseBase<Derived>& v) {
  json::Value a = json::Value::array();
  for (Index i = 0; i < v.size(); ++i) a.push_back(static_cast<double>(v.derived().data()[i]));
  return a;
}
inline json::Value strings(const std::vector<std::string>& v) {
  json::Value a = json::Value::array();
  for (const auto& s : v) a.push_back(s);
  return a;
}
}  // namespace detail

template <class Base>
json::Value model_to_json(const PgnnFeedforward<Base>& ff) {
  using json::Value;
  Value j = Value::object();
  j["format"] = "pgnn-model";
  j["format_version"] = kModelFormatVersion;
  j["pgnn_version"] = kVersion;
  j["method"] = ff.method;
  j["scalar"] = sizeof(typename Base::Scalar) == sizeof(float) ? "float" : "double";
  j["sample_time"] = static_cast<double>(ff.sample_time);
  j["lambda"] = static_cast<double>(ff.lambda);
  j["op_subspace"] = op_subspace_name(ff.subspace);
  Value pm = Value::object();
  pm["kind"] = Base::kKind;
  Value c = Value::object();
  for (const auto& kv : ff.model.base.constants()) c[kv.first] = kv.second;
  pm["constants"] = c;
  Value eff = Value::array();
  for (const auto& e : ff.model.effects) {
    Value ej = Value::object();
    ej["name"] = e.name();
    if (e.kind == EffectKind::user) ej["user"] = true;
    Value pj = Value::object();
    const auto names = e.parameter_names();
    for (std::size_t i = 0; i < names.size(); ++i) pj[names[i]] = static_cast<double>(e.p[i]);
    ej["parameters"] = pj;
    eff.push_back(ej);
  }
  pm["effects"] = eff;
  j["physical_model"] = pm;
  Value z = Value::object();
  z["names"] = detail::strings(ff.model.parameter_names());
  z["values"] = detail::to_array(ff.zeta);
  j["zeta"] = z;
  if (ff.zeta_physical.size() == ff.zeta.size()) j["zeta_physical"] = detail::to_array(ff.zeta_physical);
  if (ff.has_network()) {
    Value n = Value::object();
    n["inputs"] = ff.net.inputs();
    Value h = Value::array();
    for (int w : ff.net.hidden()) h.push_back(w);
    n["hidden"] = h;
    n["activation"] = "tanh";
    n["output_bias"] = false;
    Value layers = Value::array();
    for (int l = 1; l <= ff.net.num_layers(); ++l) {
      Value L = Value::object();
      L["weights"] = detail::to_array(ff.net.W(l));
      L["bias"] = detail::to_array(ff.net.b(l));
      layers.push_back(L);
    }
    n["layers"] = layers;
    n["output"] = detail::to_array(ff.net.w_out());
    j["network"] = n;
  } else {
    j["network"] = Value();
  }
  Value st = Value::object();
  st["mean"] = detail::to_array(ff.standardizer.mean);
  st["scale"] = detail::to_array(ff.standardizer.scale);
  j["standardization"] = st;
  Value env = Value::object();
  const char* en[3] = {"q", "qd", "qdd"};
  for (int i = 0; i < 3; ++i) {
    Value r = Value::array();
    r.push_back(static_cast<double>(ff.envelope.lo[i]));
    r.push_back(static_cast<double>(ff.envelope.hi[i]));
    env[en[i]] = r;
  }
  j["envelope"] = env;
  Value pv = Value::object();
  pv["data_file"] = ff.provenance.data_file;
  pv["data_hash"] = ff.provenance.data_hash;
  pv["options"] = ff.provenance.options;
  pv["pgnn_version"] = ff.provenance.version.empty() ? std::string(kVersion) : ff.provenance.version;
  j["provenance"] = pv;
  return j;
}

template <class Base>
void save_model(const PgnnFeedforward<Base>& ff, const std::string& path) {
  write_file_atomic(path, json::dump(model_to_json(ff)) + "\n");
}

// The physical model kind stored in a model file (to choose the Base type before loading).
inline std::string model_kind(const json::Value& j) { return j.at("physical_model").at("kind").as_string(); }

// User effects in the file are rebound by name to the definitions in `registry`.
template <class Base>
PgnnFeedforward<Base> model_from_json(const json::Value& j, const EffectRegistry<typename Base::Scalar>& registry,
                                      std::optional<double> expected_sample_time = std::nullopt,
                                      double sample_time_rel_tol = kSampleTimeRelTol) {
  using S = typename Base::Scalar;
  if (!j.is_object()) j.fail("expected a pgnn model object");
  if (j.at("format").as_string() != "pgnn-model") j.at("format").fail("expected \"pgnn-model\"");
  const int ver = j.at("format_version").as_int();
  if (ver != kModelFormatVersion)
    j.at("format_version")
        .fail("expected format version " + std::to_string(kModelFormatVersion) + ", got " + std::to_string(ver));
  // A double of the file as S, range-checked before the cast (out of range is undefined behaviour).
  auto to_scalar = [](const json::Value& v, double x) {
    if (!(std::abs(x) <= static_cast<double>(std::numeric_limits<S>::max())))
      v.fail(std::string("expected a number within the range of ") +
             (sizeof(S) == sizeof(float) ? "float (+-3.4e38)" : "double") + ", got " + json::detail::format_number(x));
    return static_cast<S>(x);
  };
  auto finite = [&](const json::Value& v) { return to_scalar(v, v.as_number()); };
  // Files of either scalar type load into either: float -> double is exact, double -> float
  // rounds each number to the nearest float (range-checked).
  const std::string scalar = j.at("scalar").as_string();
  if (scalar != "float" && scalar != "double")
    j.at("scalar").fail("expected \"float\" or \"double\", got " + json::detail::quote_excerpt(scalar));
  PgnnFeedforward<Base> ff;
  ff.method = j.at("method").as_string();
  if (ff.method != "physical" && ff.method != "pgnn-ls" && ff.method != "pgnn-op")
    j.at("method").fail("expected \"physical\", \"pgnn-ls\" or \"pgnn-op\"");
  ff.sample_time = finite(j.at("sample_time"));
  if (!(ff.sample_time > S(0))) j.at("sample_time").fail("expected a positive sample time in seconds");
  if (expected_sample_time) {
    const double ts = static_cast<double>(ff.sample_time), want = *expected_sample_time;
    if (!(sample_time_rel_tol >= 0.0)) PGNN_THROW("model_from_json: sample_time_rel_tol must be >= 0");
    if (!(std::abs(ts - want) <= sample_time_rel_tol * std::abs(want)))
      j.at("sample_time")
          .fail("the model was trained at Ts = " + json::detail::format_number(ts) +
                " s, but the controller runs at Ts = " + json::detail::format_number(want) + " s (relative difference " +
                json::detail::format_number(std::abs(ts - want) / std::abs(want)) + ", tolerance " +
                json::detail::format_number(sample_time_rel_tol) + ")");
  }
  ff.lambda = finite(j.at("lambda"));
  if (!(ff.lambda >= S(0))) j.at("lambda").fail("expected lambda >= 0");
  const std::string sub = j.at("op_subspace").as_string();
  if (sub == "regressor") ff.subspace = OpSubspace::regressor;
  else if (sub == "tangent") ff.subspace = OpSubspace::tangent;
  else j.at("op_subspace").fail("expected \"regressor\" or \"tangent\"");

  const json::Value& pm = j.at("physical_model");
  const std::string kind = pm.at("kind").as_string();
  if (kind != Base::kKind)
    pm.at("kind").fail("expected physical model \"" + std::string(Base::kKind) + "\", got \"" + kind + "\"");
  const json::Value& consts = pm.at("constants");
  for (const auto& name : Base::constant_names()) ff.model.base.set_constant(name, static_cast<double>(finite(consts.at(name))));
  for (const auto& e : pm.at("effects").as_array()) {
    Effect<S> ef;
    const json::Value& nm = e.at("name");
    const std::string name = nm.as_string();
    const bool user = e.find("user") != nullptr && e.at("user").as_bool();
    bool builtin = false;
    for (int i = 0; i < kEffectKinds && !user; ++i)
      if (name == effect_name(static_cast<EffectKind>(i))) {
        ef.kind = static_cast<EffectKind>(i);
        builtin = true;
      }
    if (!builtin) {
      ef.user = registry.find(name);
      if (!ef.user) {
        if (user)
          nm.fail("user effect '" + name + "' is not registered with the loader (registered: " + registry.names_text() +
                  "); pass an EffectRegistry holding its definition to load_model");
        try {
          effect_kind_from_name(name);
        } catch (const Error& err) {
          nm.fail(std::string(err.what()) +
                  ", or a user effect registered with the loader (registered: " + registry.names_text() + ")");
        }
      }
      ef.kind = EffectKind::user;
    }
    const auto pn = ef.parameter_names();
    for (std::size_t i = 0; i < pn.size(); ++i) {
      const json::Value& pv = e.at("parameters");
      if (!ef.is_user() && effect_parameter_defaults_to_zero(ef.kind, int(i)) && !pv.contains(pn[i])) ef.p[i] = S(0);
      else ef.p[i] = finite(pv.at(pn[i]));
    }
    try {
      ef.validate("effect");
    } catch (const Error& err) {
      e.fail(err.what());
    }
    ff.model.effects.push_back(ef);
  }
  const json::Value& z = j.at("zeta");
  const auto& names = z.at("names").as_array();
  const std::vector<std::string> want = ff.model.parameter_names();
  if (names.size() != want.size())
    z.at("names").fail("expected " + std::to_string(want.size()) + " parameter names for this physical model, got " +
                       std::to_string(names.size()));
  for (std::size_t i = 0; i < want.size(); ++i)
    if (names[i].as_string() != want[i]) names[i].fail("expected parameter \"" + want[i] + "\"");
  const auto zv = z.at("values").as_number_array(want.size());
  ff.zeta.resize(Index(want.size()));
  for (std::size_t i = 0; i < want.size(); ++i) ff.zeta(Index(i)) = to_scalar(z.at("values").at(i), zv[i]);
  if (const json::Value* zp = j.find("zeta_physical")) {
    const auto pv = zp->as_number_array(want.size());
    ff.zeta_physical.resize(Index(want.size()));
    for (std::size_t i = 0; i < want.size(); ++i) ff.zeta_physical(Index(i)) = to_scalar(zp->at(i), pv[i]);
  }

  const json::Value& n = j.at("network");
  if (!n.is_null()) {
    const int inputs = n.at("inputs").as_int(kPhysicsGuidedInputs, kPhysicsGuidedInputs);
    std::vector<int> hidden;
    for (const auto& h : n.at("hidden").as_array()) hidden.push_back(h.as_int(1, 4096));
    if (hidden.size() > 64) n.at("hidden").fail("expected at most 64 hidden layers");
    if (n.at("activation").as_string() != "tanh") n.at("activation").fail("expected \"tanh\"");
    if (n.at("output_bias").as_bool()) n.at("output_bias").fail("expected false (the output layer has no bias)");
    if (Mlp<S>::count_params(inputs, hidden) > Index(50000000))
      n.at("hidden").fail("expected a network of at most 50 million parameters");
    ff.net = Mlp<S>(inputs, hidden);
    const auto& layers = n.at("layers").as_array();
    if (layers.size() != hidden.size())
      n.at("layers").fail("expected " + std::to_string(hidden.size()) + " layers (one per hidden width), got " +
                          std::to_string(layers.size()));
    VectorX<S>& p = ff.net.params();
    auto copy = [&](const json::Value& v, std::size_t count, Index off) {
      const auto a = v.as_number_array(count);
      for (std::size_t i = 0; i < count; ++i) p(off + Index(i)) = to_scalar(v.at(i), a[i]);
    };
    for (int l = 1; l <= ff.net.num_layers(); ++l) {
      const json::Value& L = layers[std::size_t(l - 1)];
      copy(L.at("weights"), std::size_t(ff.net.width(l)) * std::size_t(ff.net.width(l - 1)), ff.net.weight_offset(l));
      copy(L.at("bias"), std::size_t(ff.net.width(l)), ff.net.bias_offset(l));
    }
    copy(n.at("output"), std::size_t(ff.net.width(ff.net.num_layers())), ff.net.output_offset());
  }
  const json::Value& st = j.at("standardization");
  const auto mean = st.at("mean").as_number_array(kPhysicsGuidedInputs);
  const auto scale = st.at("scale").as_number_array(kPhysicsGuidedInputs);
  ff.standardizer.mean.resize(kPhysicsGuidedInputs);
  ff.standardizer.scale.resize(kPhysicsGuidedInputs);
  for (int i = 0; i < kPhysicsGuidedInputs; ++i) {
    ff.standardizer.mean(i) = to_scalar(st.at("mean").at(std::size_t(i)), mean[std::size_t(i)]);
    ff.standardizer.scale(i) = to_scalar(st.at("scale").at(std::size_t(i)), scale[std::size_t(i)]);
    if (!(ff.standardizer.scale(i) > S(0)) || !std::isfinite(static_cast<double>(ff.standardizer.scale(i))))
      st.at("scale").at(std::size_t(i)).fail("expected a positive finite scale");
  }
  const json::Value& env = j.at("envelope");
  const char* en[3] = {"q", "qd", "qdd"};
  for (int i = 0; i < 3; ++i) {
    const auto r = env.at(en[i]).as_number_array(2);
    // +-max of double is the unbounded default (Envelope<double>{}): it stays unbounded in S.
    auto bound = [&](std::size_t k) {
      const double x = r[k];
      if (std::abs(x) == std::numeric_limits<double>::max())
        return x < 0 ? std::numeric_limits<S>::lowest() : std::numeric_limits<S>::max();
      return to_scalar(env.at(en[i]).at(k), x);
    };
    ff.envelope.lo[i] = bound(0);
    ff.envelope.hi[i] = bound(1);
    if (!(r[0] <= r[1])) env.at(en[i]).fail("expected [low, high] with low <= high");
  }
  const json::Value& pv = j.at("provenance");
  ff.provenance.data_file = pv.at("data_file").as_string();
  ff.provenance.data_hash = pv.at("data_hash").as_string();
  ff.provenance.options = pv.at("options").as_string();
  ff.provenance.version = pv.at("pgnn_version").as_string();
  return ff;
}

template <class Base>
PgnnFeedforward<Base> model_from_json(const json::Value& j, std::optional<double> expected_sample_time = std::nullopt,
                                      double sample_time_rel_tol = kSampleTimeRelTol) {
  return model_from_json<Base>(j, EffectRegistry<typename Base::Scalar>{}, expected_sample_time, sample_time_rel_tol);
}

// Parses a model file within kModelFileLimits; a larger file is refused before it is read.
inline json::Value parse_model_file(const std::string& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec && size > kModelFileLimits.max_bytes)
    PGNN_THROW(path + ": file is too large for a model file (" + std::to_string(size) + " bytes; a model file is at most " +
               std::to_string(kModelFileLimits.max_bytes >> 20) + " MiB, a 2 x 30 network takes about 30 KB)");
  return json::parse_file(path, kModelFileLimits);
}

// Loads and validates a model file; with expected_sample_time, a model trained at a sample time
// that differs by more than sample_time_rel_tol (relative) is rejected. A file with user effects
// needs the registry that defines them.
template <class Base>
PgnnFeedforward<Base> load_model(const std::string& path, const EffectRegistry<typename Base::Scalar>& registry,
                                 std::optional<double> expected_sample_time = std::nullopt,
                                 double sample_time_rel_tol = kSampleTimeRelTol) {
  return model_from_json<Base>(parse_model_file(path), registry, expected_sample_time, sample_time_rel_tol);
}
inline std::string peek_model_kind(const std::string& path) { return model_kind(parse_model_file(path)); }

template <class Base>
PgnnFeedforward<Base> load_model(const std::string& path, std::optional<double> expected_sample_time = std::nullopt,
                                 double sample_time_rel_tol = kSampleTimeRelTol) {
  return model_from_json<Base>(parse_model_file(path), EffectRegistry<typename Base::Scalar>{}, expected_sample_time,
                               sample_time_rel_tol);
}

}  // namespace pgnn
