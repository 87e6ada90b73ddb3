// libFuzzer target: the KRL front end (lexer, parser, and Resolve on what parses) on any text,
// as `binpick krl check` and the KUKA twin take a .src. Errors are reported, never a crash.
#include <cstddef>
#include <cstdint>
#include <string>

#include <binpick/hw/errors.hpp>
#include <binpick/krl/krl.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const binpick::krl::ParseResult r = binpick::krl::Parse(text, "fuzz.src");
    if (r.errors.empty()) (void)binpick::krl::Resolve({r.module});
  } catch (const binpick::Error&) {
  }
  return 0;
}
