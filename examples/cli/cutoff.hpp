#pragma once
// The automatic derivative cut-off of `pgnn fit` and `pgnn discover`: chosen by the model, i.e. the
// physical fit's cross-validated residual (contiguous blocks, each held out once) over a grid of
// cut-offs on the first training record, the highest within a tolerance of the best
// (preprocess/cutoff_search.hpp); every record then uses that cut-off. Where no cut-off gives a
// finite residual, the model-free noise-floor rule chooses. A given --cutoff, --filter-order 0 or a
// preset leave the options alone. See docs/preprocessing.md.
#include <pgnn/preprocess/cutoff_search.hpp>

#include <string>

#include "common.hpp"
#include "data.hpp"
#include "models.hpp"

namespace pgnn::cli {

// Sets d.cutoff_hz and returns why (empty when the cut-off was not automatic).
template <class Entry>
std::string choose_cutoff_for_model(DataOptions& d, const std::string& file, const ModelOptions& mo, bool fix_mass, bool quiet,
                                    const char* command) {
  if (d.cutoff_hz > 0 || d.filter_order <= 0 || d.preset != "none") return {};
  AugmentedModel<typename Entry::Base> model(Entry::make(mo));
  PhysicalFitOptions<double> po;
  if (fix_mass) po.fixed = Entry::structurally_free();
  const preprocess::RawRecord raw = read_record(d, file);
  preprocess::ModelCutoffChoice choice;
  try {
    choice = preprocess::choose_cutoff_by_model(raw, record_options(d),
                                                preprocess::physical_validation_score(model, Entry::initial_guess(), po));
  } catch (const Error&) {
    // No cut-off gave a finite residual (a short record, data that cannot identify the model):
    // the model-free rule chooses, and the fit reports what is wrong with the data.
    return {};
  }
  d.cutoff_hz = choice.cutoff_hz;
  if (!choice.warning.empty()) print_note(quiet, "pgnn " + std::string(command) + ": warning: " + choice.warning);
  return choice.reason;
}

}  // namespace pgnn::cli
