#pragma once
// Parallel filtering of the observations (IDIM-LS practice, see discovery/decimation.hpp). When the
// rows of a record are a low-passed and decimated version of its full-rate samples, the measured
// input on a row went through that filter, so the model's prediction must go through it too:
// filtering q, qd, qdd alone does not filter a nonlinear column such as sign(qd), and the friction
// step of the input is then smoothed while the model's is not.
//
// An ObservationMap holds the full-rate motion and the linear map that takes a full-rate column to
// the rows. The model is evaluated on `full` and every column goes through `apply`. Where the rows
// are the full-rate samples themselves the map is empty (operator bool is false).
#include <functional>
#include <utility>
#include <vector>

#include "../error.hpp"
#include "../types.hpp"

namespace pgnn {

template <class S>
struct ObservationMap {
  Motion<S> full;
  std::function<VectorX<S>(const VectorX<S>&)> apply;
  explicit operator bool() const { return bool(apply); }
  MatrixX<S> columns(const MatrixX<S>& C) const {
    MatrixX<S> R;
    for (Index c = 0; c < C.cols(); ++c) {
      const VectorX<S> y = apply(C.col(c));
      if (c == 0) R.resize(y.size(), C.cols());
      R.col(c) = y;
    }
    return R;
  }
};

// Records joined back to back: each record's map on its own segment of the joined full-rate motion,
// the rows in the records' order. A record whose map is empty contributes its rows as they are.
// Empty when every record's map is.
template <class S>
ObservationMap<S> join_observations(const std::vector<ObservationMap<S>>& maps, const std::vector<Motion<S>>& rows) {
  if (maps.size() != rows.size()) PGNN_THROW("join_observations: one map per record expected");
  bool any = false;
  for (const auto& m : maps) any = any || bool(m);
  if (!any) return {};
  std::vector<Motion<S>> full;
  std::vector<std::function<VectorX<S>(const VectorX<S>&)>> parts;
  std::vector<Index> full_size, row_size;
  for (std::size_t i = 0; i < maps.size(); ++i) {
    full.push_back(maps[i] ? maps[i].full : rows[i]);
    parts.push_back(maps[i] ? maps[i].apply : [](const VectorX<S>& x) { return x; });
    full_size.push_back(full.back().size());
    row_size.push_back(rows[i].size());
  }
  ObservationMap<S> out;
  out.full = concatenate(full);
  out.apply = [parts, full_size, row_size](const VectorX<S>& col) {
    Index nf = 0, nr = 0;
    for (std::size_t i = 0; i < parts.size(); ++i) nf += full_size[i], nr += row_size[i];
    if (col.size() != nf) PGNN_THROW("observation map: expected a full-rate column of " + std::to_string(nf) + " samples");
    VectorX<S> y(nr);
    Index at = 0, ar = 0;
    for (std::size_t i = 0; i < parts.size(); ++i) {
      const VectorX<S> yi = parts[i](VectorX<S>(col.segment(at, full_size[i])));
      if (yi.size() != row_size[i]) PGNN_THROW("observation map: a record's map returned the wrong number of rows");
      y.segment(ar, row_size[i]) = yi;
      at += full_size[i], ar += row_size[i];
    }
    return y;
  };
  return out;
}

// The map followed by a choice of rows (e.g. the training split).
template <class S>
ObservationMap<S> select_observed_rows(ObservationMap<S> map, std::vector<Index> rows) {
  if (!map) return map;
  auto inner = std::move(map.apply);
  map.apply = [inner, rows](const VectorX<S>& col) {
    const VectorX<S> y = inner(col);
    VectorX<S> v(Index(rows.size()));
    for (std::size_t i = 0; i < rows.size(); ++i) {
      if (rows[i] < 0 || rows[i] >= y.size()) PGNN_THROW("observation map: row index out of range");
      v(Index(i)) = y(rows[i]);
    }
    return v;
  };
  return map;
}

// The model's prediction f_M(zeta) and its Jacobian on the rows: through the map when there is
// one, else on the rows themselves.
template <class Model, class S>
VectorX<S> observed_prediction(const Model& model, const VectorX<S>& zeta, const ObservationMap<S>& map, const Motion<S>& rows) {
  if (!map) return model.evaluate(rows, zeta);
  VectorX<S> y = map.apply(model.evaluate(map.full, zeta));
  if (y.size() != rows.size()) PGNN_THROW("observation map: it gives a different number of rows than the record has");
  return y;
}

template <class Model, class S>
MatrixX<S> observed_jacobian(const Model& model, const VectorX<S>& zeta, const ObservationMap<S>& map, const Motion<S>& rows) {
  return map ? map.columns(model.jacobian(map.full, zeta)) : model.jacobian(rows, zeta);
}

// What evaluating the physical model on the rows misses: apply(f_M(full)) - f_M(rows). Subtracted
// from the measured input, it leaves u - f_M(rows) equal to the observed residual
// u - apply(f_M(full)), so a network trained or evaluated on the rows sees what the filtered
// physical model leaves (zero without a map).
template <class Model, class S>
VectorX<S> observation_correction(const Model& model, const VectorX<S>& zeta, const ObservationMap<S>& map,
                                  const Motion<S>& rows) {
  if (!map) return VectorX<S>::Zero(rows.size());
  return observed_prediction(model, zeta, map, rows) - model.evaluate(rows, zeta);
}

}  // namespace pgnn
