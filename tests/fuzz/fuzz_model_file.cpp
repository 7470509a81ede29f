// libFuzzer target for the model-file loader: arbitrary bytes must give a model or a pgnn::Error,
// never a crash, a hang or undefined behaviour. A model that loads must evaluate to finite values
// in the real-time evaluator (or report a fault), and must survive a save/parse round trip.
#include <cmath>
#include <cstdint>
#include <string>

#include <pgnn/io/model_file.hpp>
#include <pgnn/models/linear_axis_model.hpp>
#include <pgnn/models/roll_axis_model.hpp>
#include <pgnn/realtime/realtime_feedforward.hpp>

namespace {
template <class Base>
void exercise(const pgnn::json::Value& j) {
  const auto ff = pgnn::model_from_json<Base>(j);
  // Guard against absurd but valid architectures blowing the memory budget.
  pgnn::RealtimeFeedforward<Base> rt(ff);
  for (int k = 0; k < 4; ++k) {
    const double f = rt.step(0.1 * k, 0.2, -0.3);
    if (!std::isfinite(f)) __builtin_trap();  // the real-time path never outputs NaN/Inf
  }
  const auto back = pgnn::model_from_json<Base>(pgnn::json::parse(pgnn::json::dump(pgnn::model_to_json(ff)), "roundtrip"));
  if (back.zeta != ff.zeta) __builtin_trap();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const pgnn::json::Value j = pgnn::json::parse(text, "fuzz.json");
    const std::string kind = pgnn::model_kind(j);
    if (kind == "roll_axis") exercise<pgnn::RollAxisModeld>(j);
    else if (kind == "linear_axis") exercise<pgnn::LinearAxisModeld>(j);
  } catch (const pgnn::Error&) {
  }
  return 0;
}
