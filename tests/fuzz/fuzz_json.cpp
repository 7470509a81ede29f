// libFuzzer target for pgnn::json: parsing must either succeed or throw pgnn::Error, and whatever
// parses must dump and re-parse to the identical value and text.
#include <pgnn/io/json.hpp>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  pgnn::json::Value v;
  try {
    v = pgnn::json::parse(text, "fuzz.json");
  } catch (const pgnn::Error&) {
    return 0;
  }
  // No try from here on: a parsed value must always be writable.
  for (int indent : {2, 0}) {
    const std::string once = pgnn::json::dump(v, indent);
    const pgnn::json::Value back = pgnn::json::parse(once, "dump.json");
    if (!(back == v)) std::abort();
    if (pgnn::json::dump(back, indent) != once) std::abort();
  }
  return 0;
}
