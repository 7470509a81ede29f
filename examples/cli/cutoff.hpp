#pragma once
// The automatic derivative cut-off of `pgnn fit` and `pgnn discover`: chosen by the model, i.e. the
// physical fit's cross-validated residual (contiguous blocks, each held out once, of every training
// record, one fit per fold over all of them) over a grid of cut-offs, the highest within a
// tolerance of the best (preprocess/cutoff_search.hpp); every record then uses that cut-off. Where no cut-off gives a
// finite residual, or fewer than half of them do (the choice is then unreliable, which
// a warning says), the model-free noise-floor rule chooses. A given --cutoff, --filter-order 0 or a
// preset leave the options alone. Below the grid's usual floor (longer edges) only for a clear
// gain, which the note says; a warning where the record's length limits the smoothing, and where
// derivative noise dominates the residual at the cut-off used.
// See docs/preprocessing.md.
#include <pgnn/preprocess/cutoff_search.hpp>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "common.hpp"
#include "data.hpp"
#include "models.hpp"

namespace pgnn::cli {

struct CutoffOutcome {
  std::string reason;                 // why this cut-off (empty when it was not automatic)
  std::vector<std::string> warnings;  // for the report's preprocessing warnings (also printed)
};

// Sets d.cutoff_hz when it is automatic (chosen on all of `files`: pgnn fit's training and
// validation records), and says why; the cut-off used (given or automatic) is checked: does
// derivative noise dominate the physical fit's residual on the first file at it?
template <class Entry>
CutoffOutcome choose_cutoff_for_model(DataOptions& d, const std::vector<std::string>& files, const ModelOptions& mo,
                                      bool fix_mass, bool quiet, const char* command) {
  CutoffOutcome out;
  if (d.filter_order <= 0 || d.preset != "none") return out;
  AugmentedModel<typename Entry::Base> model(Entry::make(mo));
  PhysicalFitOptions<double> po;
  if (fix_mass) po.fixed = Entry::structurally_free();
  std::vector<preprocess::RawRecord> raws;
  for (const std::string& f : files)  // with --split-at-gaps the pieces, each a record as in the fit
    for (preprocess::RawRecord& r : read_pieces(d, f).records) raws.push_back(std::move(r));
  const preprocess::RawRecord& raw = raws.front();
  const std::string& file = files.front();
  std::string all = file;  // the choice's warnings concern every training record
  for (std::size_t i = 1; i < files.size(); ++i) all += ", " + files[i];
  const std::string who = "pgnn " + std::string(command) + ": ";
  const auto warn = [&](const std::string& where, const std::string& w) {
    out.warnings.push_back(where + ": " + w);
    print_note(quiet, who + "warning: " + where + ": " + w);
  };
  if (!(d.cutoff_hz > 0)) {
    preprocess::ModelCutoffChoice choice;
    try {
      choice = preprocess::choose_cutoff_by_model(raws, record_options(d),
                                                  preprocess::physical_validation_score(model, Entry::initial_guess(), po));
    } catch (const Error&) {
      // No cut-off gave a finite residual (a short record, data that cannot identify the model):
      // the model-free rule chooses, and the fit reports what is wrong with the data.
      return out;
    }
    if (!choice.reliable()) {
      // The model-free rule chooses; prepare_record's description gives its reason.
      warn(all, choice.warning + "; the model-free noise-floor rule chooses the cut-off instead");
      return out;
    }
    d.cutoff_hz = choice.cutoff_hz;
    d.cutoff_chosen = true;
    out.reason = choice.reason;
    // One record's best cut-off scatters with its trajectory (docs/preprocessing.md, "Several
    // training records"): say what would make the choice hold for the axis's other logs.
    if (raws.size() == 1 && std::string(command) == "fit")
      out.reason +=
          "; a second record of another trajectory (--data or --validation-data) makes the choice hold better "
          "for the axis's other logs";
    std::size_t shortest = raw.position.size();
    for (const preprocess::RawRecord& r : raws) shortest = std::min(shortest, r.position.size());
    if (20 * choice.edge_samples > shortest) {
      // Below the usual floor: the model then needs longer records in pgnn eval too.
      const std::string e = std::to_string(choice.edge_samples);
      out.reason += "; it drops " + e + " samples at each end, so records need more than 2 x " + e + " + 10 samples";
      char fc[32];
      std::snprintf(fc, sizeof fc, "%.4g", choice.cutoff_hz);
      print_note(quiet, who + "note: the cut-off " + fc + " Hz drops " + e +
                            " samples at each end of every record (pgnn eval included)");
    }
    if (!choice.limit.empty()) warn(all, choice.limit);
  }
  // Does derivative noise dominate the residual at the cut-off used? A given one may be too high;
  // at the automatic one (the smallest cross-validated residual) the position's resolution or
  // noise limits the fit, which the user should know before reading the residual as the model's.
  try {
    const std::string w = preprocess::check_derivative_noise(model, Entry::initial_guess(), raw, record_options(d), po);
    char fc[32];
    std::snprintf(fc, sizeof fc, "%.4g", d.cutoff_hz);
    if (!w.empty())
      warn(file, w + (out.reason.empty() ? std::string(", or a lower cut-off (at the given cut-off ") + fc + " Hz)"
                                         : std::string(" (at the automatic cut-off ") + fc +
                                               " Hz: the derivative estimate, not the model, limits this fit)"));
  } catch (const Error&) {
    // The fit itself reports what is wrong with the data.
  }
  return out;
}

}  // namespace pgnn::cli
