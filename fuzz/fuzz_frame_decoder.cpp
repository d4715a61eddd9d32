// Fuzzes the robot-protocol frame decoder and the message decoder behind it:
// arbitrary bytes, fed in arbitrary chunks, must never crash, never read out
// of bounds and never buffer past the frame limit; every payload that comes
// out must decode to a message or a clean error, and a decoded message must
// survive a round trip through the encoder.
#include "icart/api/framing.hpp"
#include "icart/api/robot_protocol.hpp"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  // The first byte picks the chunk size, so partial headers get exercised.
  const std::size_t chunk = 1 + data[0] % 17;
  const char* p = reinterpret_cast<const char*>(data + 1);
  std::size_t n = size - 1;
  constexpr std::size_t kLimit = 4096;
  icart::api::FrameDecoder dec(kLimit);
  std::string payload;
  while (n > 0) {
    const std::size_t k = n < chunk ? n : chunk;
    dec.feed(p, k);
    p += k;
    n -= k;
    if (dec.buffered() > kLimit + icart::api::kFrameHeaderSize + chunk) std::abort();
    for (;;) {
      const auto st = dec.next(payload);
      if (st != icart::api::FrameDecoder::Status::frame) break;
      if (payload.size() > kLimit) std::abort();
      const auto msg = icart::api::robot::decode(payload);
      if (msg.ok()) {
        const auto again = icart::api::robot::decode(icart::api::robot::encode(*msg.value));
        if (!again.ok()) std::abort();
      }
    }
  }
  return 0;
}
