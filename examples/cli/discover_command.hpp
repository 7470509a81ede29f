#pragma once
// `pgnn discover`: where do the physical model and the log disagree, which named effect is
// missing? Localises the residual, names effects from the candidate library with a calibrated
// (block-bootstrap, family-wise) test, confirms each on held-out rows, adds it and refits.
// Writes a JSON report (--report), a text summary on stdout, figures (--plot DIR) and, with
// --out, the augmented physical model as a model file.
#include <pgnn/discovery/controller_view.hpp>
#include <pgnn/discovery/discovery.hpp>
#include <pgnn/feedforward/pgnn_feedforward.hpp>
#include <pgnn/fit/starting_fit.hpp>
#include <pgnn/io/atomic_file.hpp>
#include <pgnn/io/csv.hpp>
#include <pgnn/io/json.hpp>
#include <pgnn/io/model_file.hpp>
#include <pgnn/signal/butterworth.hpp>
#include <pgnn/sim/position_controller.hpp>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "args.hpp"
#include "common.hpp"
#include "cutoff.hpp"
#include "data.hpp"
#include "models.hpp"
#include "plots.hpp"

namespace pgnn::cli {

struct DiscoverOptions {
  DataOptions data;
  std::string model = "linear-axis";
  ModelOptions model_options;
  std::string initial, fix;
  double heldout = 0.3, alpha = 0.01;
  int segments = 10, replicates = 199, max_effects = 6;
  long long seed = 12345;
  std::string effects;  // comma-separated kinds; empty: all
  std::string controller = "none";
  std::string instrument = "auto";  // auto: the logged reference's motion, beside a measured position
  double kp = 160.18, kv = 243.45;
  std::string report, plot_dir, out;
  bool idim_ls = false;  // the same as --preset idim-ls
};

inline const char* discover_summary() { return "name the effects missing from the physical model (model discrepancy)"; }

// A described position loop (sim/position_controller.hpp), as opposed to the named EMPS loops.
inline bool is_controller_spec(const std::string& s) { return s.rfind("pid:", 0) == 0 || s.rfind("cascade:", 0) == 0; }

namespace discover_detail {

inline json::Value region_json(const discovery::Region& g) {
  json::Value r = json::Value::object();
  r["variable"] = g.variable;
  r["lo"] = g.lo;
  r["hi"] = g.hi;
  r["samples"] = double(g.samples);
  r["mean"] = g.mean;
  r["rms"] = g.rms;
  r["z"] = g.z;
  return r;
}

inline std::string fmt(double v, int prec = 3) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", prec, v);
  return b;
}

// d: the log's records joined (with --split-at-gaps the pieces of f, each prepared on its own).
template <class Entry>
int discover_with(const ArgParser& p, const DiscoverOptions& o, const LoadedData& d, const LoadedFile& f) {
  using Base = typename Entry::Base;
  using Model = AugmentedModel<Base>;
  Model model(Entry::make(o.model_options));
  const auto names = model.parameter_names();
  VectorX<double> z0 = Entry::initial_guess();
  std::vector<bool> nonneg;
  for (int i = 0; i < model.num_params(); ++i) nonneg.push_back(model.nonnegative(i));
  parse_initial(p, "--initial", o.initial, names, nonneg, z0);
  auto index_of = [&](const std::string& opt, const std::string& n) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == n) return int(i);
    p.bad(opt, "unknown parameter " + quote_arg(n));
  };
  discovery::DiscoveryOptions<double> opt;
  for (const std::string& n : o.fix.empty() ? std::vector<std::string>{} : split_list(o.fix))
    opt.fit.fixed.push_back(index_of("--fix", n));
  opt.naming.alpha = o.alpha;
  opt.naming.replicates = o.replicates;
  opt.naming.seed = std::uint64_t(o.seed);
  opt.max_effects = o.max_effects;
  opt.candidates.v_eps = o.model_options.v_eps;  // the Coulomb candidates use the linear axis's sign (0: exact)
  if (!o.effects.empty()) {
    opt.candidates.kinds.clear();
    for (const std::string& n : split_list(o.effects)) {
      try {
        opt.candidates.kinds.push_back(effect_kind_from_name(n));
      } catch (const Error& e) {
        p.bad("--effects", e.what());
      }
    }
  }
  if (!d.has_input()) throw Error(o.data.file + ": the log has no input column");
  if (d.observation) {
    // --decimate N or --preset idim-ls: the model's and the candidates' columns are decimated like
    // the input (parallel decimation, as pgnn fit does; with the preset the relative error is the
    // published IDIM-LS one); the loop can do that for a model linear in its parameters.
    if (model.num_nonlinear() == 0) opt.observation = d.observation;
    else
      std::fprintf(stderr,
                   "pgnn discover: note: --decimate: the %s model is not linear in its parameters, so its columns are not "
                   "decimated like the input (a nonlinear column such as a friction sign keeps a sharper step than the "
                   "input's); --pick-every N avoids the mismatch\n",
                   Base::kKind);
  }
  const auto split = discovery::interleaved_split(d.motion.size(), o.heldout, o.segments);

  // Simulation view: the model in the known loop, driven by the logged reference.
  discovery::SimulationError<Base> simerr;
  std::vector<double> qref, qmeas;
  if (o.controller != "none" && f.records.size() > 1)
    throw Error(o.data.file + ": --controller simulates the loop over the whole log, which --split-at-gaps cut into " +
                std::to_string(f.records.size()) +
                " records at breaks of its time column: give --controller none, or a log without breaks");
  if (o.controller != "none") {
    // The reference and the measured position read as the fit reads a position (missing values
    // repaired, in the model's unit); the gains are per the log's unit (docs/controller.md), so
    // they are rescaled the other way.
    const preprocess::RecordOptions ro = record_options(o.data);
    const auto position_of = [&](const std::string& features) {
      DataOptions read = o.data;
      read.features = features;
      read.input_required = false;
      return preprocess::detail::model_position(read_record(read, o.data.file), ro);
    };
    qref = position_of("reference");
    qmeas = position_of("measured");
    qref.resize(std::min(qref.size(), qmeas.size()));  // the last rows with a missing value are dropped
    qmeas.resize(qref.size());
    const double Ts = d.sample_time;
    auto rms_gap = [qmeas](const VectorX<double>& q) {
      double e = 0;
      for (Index k = 0; k < q.size(); ++k) e += std::pow(q(k) - qmeas[std::size_t(k)], 2);
      return std::sqrt(e / double(q.size()));
    };
    if (is_controller_spec(o.controller)) {
      // A described loop (docs/controller.md), driven by the logged reference.
      const auto spec = sim::with_position_scale(sim::parse_position_controller(o.controller), ro.position_scale);
      Motion<double> ref;
      ref.q = Eigen::Map<const VectorX<double>>(qref.data(), Index(qref.size()));
      const auto qd = signal::central_difference(qref, Ts);
      ref.qd = Eigen::Map<const VectorX<double>>(qd.data(), Index(qd.size()));
      ref.qdd = VectorX<double>::Zero(ref.size());  // read only by a feedforward; none was active here
      simerr = [ref, qmeas, spec, Ts, rms_gap](const Model& md, const VectorX<double>& z) {
        return rms_gap(discovery::simulate_model_loop(md, z, ref.size(), Ts, qmeas[0], 0.0,
                                                      discovery::position_controller_loop(spec, ref, Ts), 4)
                           .q);
      };
    } else {
      discovery::EmpsController c;
      c.kp = o.kp;  // emps-parallel: [u/pos]; emps-cascade: [1/s]
      c.kv = o.kv / ro.position_scale;
      if (o.controller == "emps-parallel") c.kp /= ro.position_scale;
      c.gtau = o.data.input_scale;
      c.cascade = o.controller == "emps-cascade";
      simerr = [qref, qmeas, c, Ts, rms_gap](const Model& md, const VectorX<double>& z) {
        const VectorX<double> r = Eigen::Map<const VectorX<double>>(qref.data(), Index(qref.size()));
        return rms_gap(
            discovery::simulate_model_loop(md, z, r.size(), Ts, qmeas[0], 0.0, discovery::emps_controller<double>(r, Ts, c), 4)
                .q);
      };
    }
  }
  // The instrument: a logged reference beside the measured position, prepared exactly as the record
  // (the same grid, filter and edges). An addition must then also be confirmed through it: a closed
  // loop turns a disturbance into motion, which the measured motion's columns fit and the
  // reference's do not (DiscoveryOptions::instrument).
  bool instrumented = false;
  if (o.instrument == "auto" && o.data.features == "measured" && !o.data.reference_column.empty()) {
    if (d.observation) {
      std::fprintf(stderr,
                   "pgnn discover: note: the record is decimated (--decimate, --preset idim-ls), so additions are not "
                   "confirmed through the reference (--instrument)\n");
    } else {
      DataOptions read = o.data;
      read.features = "reference";
      read.input_required = false;
      std::vector<Motion<double>> refs;  // per record (piece), as the measured position was prepared
      const std::vector<preprocess::RawRecord> raws = read_pieces(read, o.data.file).records;
      for (std::size_t i = 0; i < raws.size() && i < f.records.size(); ++i)
        refs.push_back(preprocess::prepare_record(raws[i], f.records[i].prepared.resolved_options()).motion);
      const Motion<double> ref = concatenate(refs);
      if (ref.size() != d.motion.size() || ref.starts != d.motion.starts)
        throw Error(o.data.file + ": the reference column '" + o.data.reference_column + "' prepares to " +
                    std::to_string(ref.size()) + " rows, the measured position to " + std::to_string(d.motion.size()) +
                    ": give --instrument none");
      opt.instrument = ref;
      instrumented = true;
    }
  }
  // The same robust start as pgnn fit, on the training rows, and the same checks of the input's sign
  // and the angle's unit.
  InputSignCheck<double> sign;
  PositionUnitCheck<double> unit;
  {
    std::vector<Index> tr(split.train.begin(), split.train.end());
    const Motion<double> mtr = select_rows(d.motion, tr);
    const VectorX<double> utr = select_rows(d.input, tr);
    const VectorX<double> guess = z0;
    z0 = starting_point(model, mtr, utr, guess, opt.fit.fixed);
    const PhysicalFit<double> f0 = fit_physical(model, mtr, utr, z0, opt.fit);
    sign = check_input_sign(model, mtr, utr, f0, guess, opt.fit);
    if (sign.reversed)
      std::fprintf(stderr, "pgnn discover: warning: %s\n",
                   input_sign_message(o.data.file, sign, model.parameter_names(), f0.at_bound).c_str());
    unit = check_position_unit(model, mtr, utr, f0, guess, opt.fit);
    if (unit.degrees) std::fprintf(stderr, "pgnn discover: warning: %s\n", position_unit_message(o.data.file, unit).c_str());
  }
  const auto rep = discovery::discover(model, z0, d.motion, d.input, split, opt, simerr);
  // The initial model's share of the input's variation: a residual it hardly touched is not a
  // missing effect's.
  const double explained = explained_variance(d.input, VectorX<double>(d.input - rep.residual_before));
  if (explained < kExplainsLittle)
    std::fprintf(stderr, "pgnn discover: warning: %s\n",
                 explains_little_message(o.data.file, "physical model", explained, "record").c_str());

  // JSON report (the schema, plus details).
  json::Value j = json::Value::object();
  json::Value effects = json::Value::array();
  for (const auto& e : rep.effects) {
    json::Value x = json::Value::object();
    x["name"] = e.name;
    json::Value ps = json::Value::object(), se = json::Value::object();
    for (const auto& q : e.parameters) {
      ps[q.name] = q.value;
      se[q.name] = number_or_null(q.std_error);
    }
    x["parameters"] = ps;
    x["parameter_std_errors"] = se;
    if (e.amplitudes.size() == 1) x["amplitude"] = e.amplitudes[0].value;
    else {
      json::Value a = json::Value::object();
      for (const auto& q : e.amplitudes) a[q.name] = q.value;
      x["amplitude"] = a;
    }
    json::Value ase = json::Value::object();
    for (const auto& q : e.amplitudes) ase[q.name] = number_or_null(q.std_error);
    x["amplitude_std_errors"] = ase;
    x["p_value"] = e.p_value;
    x["heldout_gain"] = e.heldout_gain;
    x["heldout_z"] = e.heldout_z;
    x["instrument_z"] = number_or_null(e.instrument_z);
    x["rms_before"] = e.rms_before;
    x["rms_after"] = e.rms_after;
    x["heldout_rms_before"] = e.heldout_rms_before;
    x["heldout_rms_after"] = e.heldout_rms_after;
    x["relative_error_after"] = e.relative_error_after;
    x["simulation_error_before"] = number_or_null(e.sim_error_before);
    x["simulation_error_after"] = number_or_null(e.sim_error_after);
    json::Value bc = json::Value::object();
    for (std::size_t i = 0; i < e.base_after.size(); ++i) {
      json::Value b = json::Value::object();
      b["before"] = e.base_before[i].value;
      b["after"] = e.base_after[i].value;
      b["std_error"] = number_or_null(e.base_after[i].std_error);
      bc[e.base_after[i].name] = b;
    }
    x["physical_parameters"] = bc;
    effects.push_back(x);
  }
  j["effects"] = effects;
  json::Value ni = json::Value::array();
  for (const auto& n : rep.not_identifiable) {
    json::Value x = json::Value::object();
    x["name"] = n.name;
    x["absorbed_by"] = n.absorbed_by;
    x["message"] = "not identifiable from this data (absorbed by " + n.absorbed_by + ")";
    ni.push_back(x);
  }
  j["not_identifiable"] = ni;
  json::Value regions = json::Value::array();
  for (const auto& g : rep.before.regions) regions.push_back(region_json(g));
  j["regions"] = regions;
  json::Value regions_after = json::Value::array();
  for (const auto& g : rep.after.regions) regions_after.push_back(region_json(g));
  j["regions_after"] = regions_after;
  j["noise_std"] = rep.before.noise_std;
  j["rms_before"] = rep.rms_before;
  j["rms_after"] = rep.rms_after;
  j["heldout_rms_before"] = rep.heldout_rms_before;
  j["heldout_rms_after"] = rep.heldout_rms_after;
  j["relative_error_before"] = rep.relative_error_before;
  j["explained_variance_before"] = explained;
  j["relative_error_after"] = rep.relative_error_after;
  j["input_sign"] = input_sign_json(sign);
  j["position_unit"] = position_unit_json(unit);
  j["instrument"] = instrumented ? "reference" : "none";
  j["simulation_error_before"] = number_or_null(rep.sim_error_before);
  j["simulation_error_after"] = number_or_null(rep.sim_error_after);
  json::Value rej = json::Value::array();
  for (const auto& e : rep.rejected) {
    json::Value x = json::Value::object();
    x["name"] = e.name;
    x["heldout_gain"] = e.heldout_gain;
    x["heldout_z"] = e.heldout_z;
    x["reason"] = e.rejected_because;
    rej.push_back(x);
  }
  j["rejected_on_heldout"] = rej;
  json::Value weak = json::Value::array();
  for (const auto& w : rep.weakly_identifiable) {
    json::Value x = json::Value::object();
    x["name"] = w.name;
    x["outside_fraction"] = w.outside_fraction;
    x["overlaps"] = w.overlaps;
    weak.push_back(x);
  }
  j["weakly_identifiable"] = weak;
  json::Value refs = json::Value::array();
  for (const auto& r : rep.refinements) {
    json::Value x = json::Value::object();
    x["parameter"] = r.parameter;
    x["before"] = r.before;
    x["after"] = r.after;
    x["accepted"] = r.accepted;
    x["heldout_z"] = r.heldout_z;
    refs.push_back(x);
  }
  j["shape_refinements"] = refs;
  j["stop"] = rep.stop;
  if (rep.gap.found) {
    json::Value g = json::Value::object(), bins = json::Value::array();
    g["message"] = rep.gap.message();
    g["variable"] = rep.gap.variable;
    g["factor"] = rep.gap.factor;  // "" or the variable the shape multiplies (bins then hold h)
    g["z"] = rep.gap.z;
    g["share"] = rep.gap.share;
    for (const auto& b : rep.gap.bins) {
      json::Value x = json::Value::object();
      x["centre"] = b.centre;
      x["mean"] = b.mean;
      x["half_width"] = b.half_width;
      x["samples"] = double(b.samples);
      bins.push_back(x);
    }
    g["bins"] = bins;
    j["not_in_library"] = g;
  }
  json::Value fin = json::Value::object();
  for (int i = 0; i < rep.model.num_params(); ++i) fin[rep.model.parameter_name(i)] = rep.zeta(i);
  j["final_parameters"] = fin;
  if (o.data.split_at_gaps) j["split_at_gaps"] = splits_json(f.split);
  if (!o.report.empty()) write_file_atomic(o.report, json::dump(j) + "\n");

  // Text summary.
  const bool angular = Entry::kAngular || !linear_unit(o.data.position_unit);
  std::ostringstream os;
  if (rep.effects.empty()) os << "nothing missing: no effect is significant (family-wise alpha " << o.alpha << ")\n";
  for (const auto& e : rep.effects) {
    os << "missing: " << e.name;
    for (const auto& q : e.parameters) {
      if (q.name == "side") continue;
      const bool ang = angular && (q.name == "q0" || q.name == "psi" || q.name == "period" || q.name == "q_c");
      const double f = ang ? 180.0 / 3.14159265358979323846 : 1.0;
      if (q.name == "q0") {
        double side = 1;
        for (const auto& s : e.parameters)
          if (s.name == "side") side = s.value;
        os << (side < 0 ? " below" : " above") << " q0";
      } else {
        os << " " << q.name;
      }
      os << " = " << fmt(q.value * f, 4) << (ang ? "\u00b0" : "") << " (\u00b1" << fmt(q.std_error * f, 2)
         << (ang ? "\u00b0" : "") << ")";
    }
    os << "; held-out residual RMS " << fmt(e.heldout_rms_before) << " \u2192 " << fmt(e.heldout_rms_after);
    if (std::isfinite(e.sim_error_after))
      os << "; simulated position error RMS " << fmt(e.sim_error_before) << " \u2192 " << fmt(e.sim_error_after);
    os << " (p = " << fmt(e.p_value, 2) << ")\n";
  }
  for (const auto& n : rep.not_identifiable)
    os << "not identifiable from this data: " << n.name << " (absorbed by " << n.absorbed_by << ")\n";
  for (const auto& w : rep.weakly_identifiable)
    os << "weakly identifiable: " << w.name << ", " << fmt(100 * w.outside_fraction, 2)
       << " % outside the model's span (overlaps " << w.overlaps << ")\n";
  for (const auto& r : rep.refinements)
    if (r.accepted) os << "shape refined: " << r.parameter << " " << fmt(r.before, 3) << " \u2192 " << fmt(r.after, 3) << "\n";
  for (const auto& e : rep.rejected) os << "not named: " << e.name << " (" << e.rejected_because << ")\n";
  if (rep.gap.found) os << rep.gap.message() << "\n";
  os << "residual RMS " << fmt(rep.rms_before) << " \u2192 " << fmt(rep.rms_after) << " (training), "
     << fmt(rep.heldout_rms_before) << " \u2192 " << fmt(rep.heldout_rms_after) << " (held-out); relative error "
     << fmt(100 * rep.relative_error_before) << " % \u2192 " << fmt(100 * rep.relative_error_after) << " %; noise std "
     << fmt(rep.before.noise_std) << "\n";
  if (!rep.before.regions.empty()) {
    const auto& g = rep.before.regions.front();
    os << "largest disagreement before: " << g.variable << " in [" << fmt(g.lo) << ", " << fmt(g.hi) << "], mean residual "
       << fmt(g.mean) << " (z = " << fmt(g.z) << "); " << rep.before.regions.size() << " significant regions before, "
       << rep.after.regions.size() << " after\n";
  }
  std::fputs(os.str().c_str(), stdout);

  // Figures: residual against q and qd, before and after.
  if (!o.plot_dir.empty()) {
    for (int v = 0; v < 2; ++v) {
      Figure f;
      f.name = v == 0 ? "discover_residual_vs_q" : "discover_residual_vs_qd";
      f.title = v == 0 ? "Residual u - f_M against position" : "Residual u - f_M against velocity";
      f.xlabel = v == 0 ? "q" : "qd";
      f.ylabel = "residual";
      f.columns = {f.xlabel, "before", "after"};
      f.data = {v == 0 ? d.motion.q : d.motion.qd, rep.residual_before, rep.residual_after};
      f.series = {{"before", "before (initial model)", "points"}, {"after", "after (with the named effects)", "points"}};
      write_figure(o.plot_dir, f);
    }
    if (rep.gap.found) {
      // The residual's shape against the variable it depends on (its knots), with its confidence band.
      Figure f;
      f.name = "discover_not_in_library";
      f.title = "Residual not explained by the library";
      f.xlabel = rep.gap.variable == "sign_qd" ? "qd" : rep.gap.variable;
      f.ylabel = rep.gap.factor.empty() ? "mean residual" : "h, the residual per unit " + rep.gap.factor;
      f.columns = {f.xlabel, "mean", "lower", "upper"};
      f.data.assign(4, VectorX<double>(Index(rep.gap.bins.size())));
      for (std::size_t i = 0; i < rep.gap.bins.size(); ++i) {
        const auto& b = rep.gap.bins[i];
        f.data[0](Index(i)) = b.centre;
        f.data[1](Index(i)) = b.mean;
        f.data[2](Index(i)) = b.mean - b.half_width;
        f.data[3](Index(i)) = b.mean + b.half_width;
      }
      f.series = {{"mean", "shape", "linespoints"}, {"lower", "95 % band", "lines"}, {"upper", "95 % band", "lines"}};
      write_figure(o.plot_dir, f);
    }
  }
  if (!o.out.empty()) {
    PgnnFeedforward<Base> ff;
    ff.model = rep.model;
    ff.zeta = rep.zeta;
    ff.sample_time = d.kept_sample_time;
    ff.method = "physical";
    ff.envelope = Envelope<double>::of(d.motion, split.train);
    save_model(ff, o.out);
  }
  return kExitOk;
}

}  // namespace discover_detail

// argv[1] == "discover".
inline int run_discover(int argc, char** argv) {
  DiscoverOptions o;
  ArgParser p("pgnn discover",
              "Finds where the physical model and the log disagree, names the missing effects, adds them and "
              "refits; reports both gap views (equation error and, with --controller, simulation error).");
  add_data_options(p, o.data);
  p.section("Model");
  add_model_option(p, &o.model, "the starting physical model");
  p.add_double("--phi", "DEG", &o.model_options.phi_deg, "roll-axis: tilt of the roll axis in degrees", -90.0, 90.0);
  p.add_double("--v-eps", "V", &o.model_options.v_eps, "linear-axis: velocity scale of the smoothed Coulomb sign; 0 = exact sign",
               0.0, 1e12);
  p.add_string("--initial", "NAME=V,...", &o.initial, "initial physical parameters");
  p.add_string(
      "--fix", "NAME,...", &o.fix,
      "parameters held at their initial value, e.g. Fc,offset to start the linear axis from mass and viscous friction only");
  p.section("Discovery");
  p.add_string("--effects", "NAME,...", &o.effects, "candidate effects searched (default: all built-in effects)");
  p.add_double("--alpha", "A", &o.alpha, "family-wise significance level per step", 1e-6, 0.5);
  p.add_int("--replicates", "N", &o.replicates, "block-bootstrap replicates", 19, 100000);
  p.add_int("--max-effects", "N", &o.max_effects, "at most this many effects are added", 0, 50);
  p.add_double("--heldout", "F", &o.heldout, "fraction of every segment held out for confirmation", 0.05, 0.9);
  p.add_int("--segments", "N", &o.segments, "segments of the interleaved train / held-out split", 1, 10000);
  p.add_int("--seed", "N", &o.seed, "seed of the bootstrap", 0, 9007199254740991LL);
  p.section("Simulation view (optional)");
  p.add_string("--controller", "SPEC", &o.controller,
               "the known position loop: emps-cascade u = kv (kp (q_ref - q) - qd), emps-parallel u = kp (q_ref - q) - kv qd "
               "(force = input scale * u, gains --kp, --kv), or a described loop pid:kp=K[,ki=K,kd=K,tf=T,"
               "on=error|measurement|velocity,umax=U] | cascade:kp=K,kv=K[,ti=T,tf=T,umax=U] in the log's units "
               "(docs/controller.md); needs --reference");
  p.add_choice("--instrument", &o.instrument, {"auto", "none"},
               "auto: with --reference and --features measured, an effect must also be confirmed on the held-out rows "
               "through the reference's motion (in a closed loop, a disturbance moves the axis, and columns of the measured "
               "motion such as a time shift's jerk fit it); none: not");
  p.add_double("--kp", "K", &o.kp, "position gain of the emps-* loops", 0.0, 1e12);
  p.add_double("--kv", "K", &o.kv, "velocity gain of the emps-* loops", 0.0, 1e12);
  p.section("Output");
  p.add_flag("--idim-ls", &o.idim_ls, "the same as --preset idim-ls (older command lines)");
  p.add_string("--report", "FILE", &o.report, "JSON report");
  p.add_string("--plot", "DIR", &o.plot_dir, "residual against q and qd, before and after (CSV + gnuplot, PNG with gnuplot)");
  p.add_string("--out", "FILE", &o.out, "write the augmented physical model as a model file");
  p.note(
      "Example (EMPS, from mass and viscous friction):\n"
      "  pgnn discover --data examples/data/emps/emps_train.csv --time t --position q_meas --input u --position-unit m \\\n"
      "    --input-scale 35.15065188248547 --cutoff 100 --decimate 10 --fix Fc,offset --reference q_ref \\\n"
      "    --controller emps-cascade --report discover.json --plot plots");
  if (!p.parse(argc, argv, 2)) return kExitOk;
  if (o.idim_ls) {
    if (p.given("--preset") && o.data.preset != "idim-ls") p.bad("--idim-ls", "contradicts --preset " + o.data.preset);
    o.data.preset = "idim-ls";
  }
  finish_data_options(p, o.data);
  check_model_options(p, o.model);
  if (o.controller != "none" && o.controller != "emps-cascade" && o.controller != "emps-parallel" &&
      !is_controller_spec(o.controller))
    p.bad("--controller", "expected none, emps-cascade, emps-parallel, pid:... or cascade:..., got " + quote_arg(o.controller));
  if (is_controller_spec(o.controller)) {
    try {
      sim::parse_position_controller(o.controller);
    } catch (const Error& e) {
      p.bad("--controller", e.what());
    }
  }
  if (o.controller != "none" && o.data.reference_column.empty())
    p.bad("--controller", "needs --reference (the logged reference column)");
  if (!o.report.empty()) prepare_output(p, "--report", o.report);
  if (!o.out.empty()) prepare_output(p, "--out", o.out);
  // The automatic cut-off is chosen by the model, as in pgnn fit (the preset has its own).
  CutoffOutcome cutoff;
  with_model(o.model, [&](auto entry) {
    cutoff = choose_cutoff_for_model<decltype(entry)>(o.data, {o.data.file}, o.model_options, false, false, "discover");
    return 0;
  });
  const LoadedFile lf = load_file(o.data);
  print_file_warnings(false, "discover", lf);
  LoadedData d = join_file(lf, o.data.sample_time_tolerance);
  if (!cutoff.reason.empty()) d.prepared.cutoff_reason = cutoff.reason;
  for (const std::string& w : cutoff.warnings) d.prepared.warnings.push_back(w);
  return with_model(o.model, [&](auto entry) { return discover_detail::discover_with<decltype(entry)>(p, o, d, lf); });
}

}  // namespace pgnn::cli
