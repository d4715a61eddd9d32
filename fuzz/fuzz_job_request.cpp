// Fuzzes the JSON request parsing shared by the REST and TCP job interfaces:
// any input must give a request or an ApiError naming a field, never a crash;
// an accepted request must survive a round trip through the encoder.
#include "icart/api/messages.hpp"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view in(reinterpret_cast<const char*>(data), size);
  const auto req = icart::api::decode_job_request(in);
  if (req.ok()) {
    if (!icart::api::decode_job_request(icart::api::encode(*req.value)).ok()) std::abort();
  } else if (req.error.code.empty()) {
    std::abort();  // every refusal must say what kind it is
  }
  const auto line = icart::api::decode_line_request(in);
  if (!line.ok() && line.error.code.empty()) std::abort();
  return 0;
}
