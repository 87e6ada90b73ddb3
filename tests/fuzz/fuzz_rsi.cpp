// libFuzzer target: the RSI documents as the PC and the controller receive them, through the
// stream framer in the chunks the input's first byte says. Anything may come; nothing may crash,
// hang, leak or read out of bounds.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include <binpick/hw/rsi.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 64;
  const std::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  binpick::hw::rsi::RobFrame rob;
  binpick::hw::rsi::SenFrame sen;
  (void)binpick::hw::rsi::ParseRob(bytes, &rob);
  (void)binpick::hw::rsi::ParseSen(bytes, &sen);
  for (const char* end_tag : {"</Rob>", "</Sen>"}) {
    binpick::hw::rsi::Framer framer(end_tag, 4096);
    for (std::size_t at = 0; at < bytes.size(); at += chunk) {
      framer.Append(std::span<const char>(bytes.data() + at, std::min(chunk, bytes.size() - at)));
      while (const auto doc = framer.Next()) {
        (void)binpick::hw::rsi::ParseRob(*doc, &rob);
        (void)binpick::hw::rsi::ParseSen(*doc, &sen);
      }
    }
  }
  // What parsed formats again within its buffer.
  char out[1024];
  if (binpick::hw::rsi::ParseSen(bytes, &sen) == binpick::hw::rsi::ParseStatus::kOk)
    (void)binpick::hw::rsi::FormatSen(sen, out);
  if (binpick::hw::rsi::ParseRob(bytes, &rob) == binpick::hw::rsi::ParseStatus::kOk)
    (void)binpick::hw::rsi::FormatRob(rob, out);
  return 0;
}
