#pragma once
// The PGNN feedforward f = f_M + f_C (Kon et al., IFAC 2023): a physical model M_zeta(q, qd, qdd)
// in parallel with a tanh network g_phi(T(q, qd, qdd)) on the physics-guided input. A model without
// a network is the physical-model-only feedforward. This is the offline (batch) object; the
// real-time evaluator is realtime/realtime_feedforward.hpp.
#include <string>
#include <vector>

#include "../input/physics_guided_input.hpp"
#include "../input/standardizer.hpp"
#include "../models/augmented_model.hpp"
#include "../nn/mlp.hpp"
#include "../op/op_regularizer.hpp"
#include "envelope.hpp"

namespace pgnn {

struct Provenance {
  std::string data_file;
  std::string data_hash;  // FNV-1a 64 of the data file, hex
  std::string options;    // the fitting options, as given
  std::string version;    // pgnn version that wrote the model
};

template <class Base>
struct PgnnFeedforward {
  using Scalar = typename Base::Scalar;
  using S = Scalar;
  using Model = AugmentedModel<Base>;

  Model model;
  VectorX<S> zeta;  // physical parameters, physical units: see model.parameter_names()
  // The physical fit the training started from (train_pgnn records it): where the network is
  // faded out, the feedforward is this physical model, not f_M with the trained zeta. Empty: zeta.
  VectorX<S> zeta_physical;
  Mlp<S> net;  // empty: physical model only
  Standardizer<S> standardizer = Standardizer<S>::identity(kPhysicsGuidedInputs);
  S lambda = S(0);  // OP weight used in training (recorded)
  OpSubspace subspace = OpSubspace::regressor;
  S sample_time = S(0);  // [s]
  Envelope<S> envelope;
  Provenance provenance;
  std::string method = "physical";  // physical | pgnn-ls | pgnn-op

  struct Output {
    VectorX<S> f, f_M, f_C;
  };

  bool has_network() const noexcept { return !net.empty(); }
  const VectorX<S>& physical_zeta() const noexcept { return zeta_physical.size() == zeta.size() ? zeta_physical : zeta; }

  // f, f_M and f_C over a time-ordered record.
  Output evaluate(const Motion<S>& m) const {
    Output o;
    o.f_M = model.evaluate(m, zeta);
    if (has_network()) {
      const MatrixX<S> T = standardizer.apply(physics_guided_input(m));
      o.f_C = net.predict(T).transpose();
    } else {
      o.f_C = VectorX<S>::Zero(m.size());
    }
    o.f = o.f_M + o.f_C;
    return o;
  }

  // f over a time-ordered record with the network's share w per sample (network_share in
  // envelope.hpp): f = f_M + f_C with f_C = w g and f_M = w f_M(zeta) + (1 - w) f_M(zeta_physical),
  // so that where the network is faded out the feedforward is the physical fit exactly.
  Output evaluate_faded(const Motion<S>& m, const VectorX<double>& w) const {
    if (w.size() != m.size()) PGNN_THROW("evaluate_faded: one network share per sample expected");
    Output o = evaluate(m);
    const VectorX<S> ws = w.cast<S>();
    o.f_C = o.f_C.cwiseProduct(ws);
    if (physical_zeta() != zeta) {
      const VectorX<S> f0 = model.evaluate(m, physical_zeta());
      o.f_M = f0 + ws.cwiseProduct(VectorX<S>(o.f_M - f0));
    }
    o.f = o.f_M + o.f_C;
    return o;
  }

  std::vector<std::pair<std::string, double>> parameters() const {
    std::vector<std::pair<std::string, double>> p;
    for (int i = 0; i < model.num_params(); ++i) p.emplace_back(model.parameter_name(i), static_cast<double>(zeta(i)));
    return p;
  }
};

}  // namespace pgnn
