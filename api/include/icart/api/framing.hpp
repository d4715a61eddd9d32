#pragma once
// Versioned, length-prefixed framing of the robot protocol.
//
// Frame = 8-byte header + payload:
//   bytes 0-1  magic 'I' 'C'
//   byte  2    protocol version (robot::kProtocolVersion)
//   byte  3    flags (0; reserved)
//   bytes 4-7  payload length, unsigned 32-bit big-endian
// The payload is UTF-8 JSON (robot_protocol.hpp). Frames over the decoder's
// limit are rejected before any payload is buffered.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace icart::api {

inline constexpr std::size_t kFrameHeaderSize = 8;
inline constexpr std::uint8_t kFrameVersion = 1;
inline constexpr std::size_t kDefaultMaxFrame = 1u << 20;  // 1 MiB

/// Header + payload, ready to write. Throws std::length_error if the payload
/// exceeds 4 GiB - 1 (misuse).
std::string encode_frame(std::string_view payload);

/// Incremental decoder: feed bytes as they arrive, pull whole payloads.
/// Any malformed header puts the decoder in a sticky error state (the stream
/// cannot be resynchronised; the connection must be closed). Not thread-safe.
class FrameDecoder {
 public:
  enum class Status { need_more, frame, bad_magic, bad_version, too_large };

  explicit FrameDecoder(std::size_t max_payload = kDefaultMaxFrame);

  /// Appends received bytes. Bytes fed after an error are ignored.
  void feed(const char* data, std::size_t n);
  void feed(std::string_view s) { feed(s.data(), s.size()); }

  /// Extracts the next complete payload into `payload` (Status::frame), or
  /// says why not. Call repeatedly until it stops returning Status::frame.
  [[nodiscard]] Status next(std::string& payload);

  [[nodiscard]] bool failed() const { return error_ != Status::need_more; }
  [[nodiscard]] std::size_t buffered() const { return buf_.size() - pos_; }

 private:
  std::size_t max_;
  std::string buf_;
  std::size_t pos_ = 0;
  Status error_ = Status::need_more;
};

std::string_view to_string(FrameDecoder::Status s);

}  // namespace icart::api
