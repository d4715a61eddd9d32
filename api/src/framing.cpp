#include "icart/api/framing.hpp"

#include <stdexcept>

namespace icart::api {

std::string encode_frame(std::string_view payload) {
  if (payload.size() > 0xffffffffull) throw std::length_error("frame payload over 4 GiB");
  const auto n = static_cast<std::uint32_t>(payload.size());
  std::string out;
  out.reserve(kFrameHeaderSize + payload.size());
  out.push_back('I');
  out.push_back('C');
  out.push_back(static_cast<char>(kFrameVersion));
  out.push_back('\0');
  out.push_back(static_cast<char>((n >> 24) & 0xff));
  out.push_back(static_cast<char>((n >> 16) & 0xff));
  out.push_back(static_cast<char>((n >> 8) & 0xff));
  out.push_back(static_cast<char>(n & 0xff));
  out.append(payload);
  return out;
}

FrameDecoder::FrameDecoder(std::size_t max_payload) : max_(max_payload) {}

void FrameDecoder::feed(const char* data, std::size_t n) {
  if (failed()) return;
  // Compact before growing so a long-lived stream does not grow without bound.
  if (pos_ > 0 && (pos_ == buf_.size() || pos_ > 65536)) {
    buf_.erase(0, pos_);
    pos_ = 0;
  }
  buf_.append(data, n);
}

FrameDecoder::Status FrameDecoder::next(std::string& payload) {
  if (failed()) return error_;
  const std::size_t avail = buf_.size() - pos_;
  // Check the magic as soon as its bytes arrive, so garbage fails fast.
  if (avail >= 1 && buf_[pos_] != 'I') return error_ = Status::bad_magic;
  if (avail >= 2 && buf_[pos_ + 1] != 'C') return error_ = Status::bad_magic;
  if (avail >= 3 && static_cast<std::uint8_t>(buf_[pos_ + 2]) != kFrameVersion) {
    return error_ = Status::bad_version;
  }
  if (avail < kFrameHeaderSize) return Status::need_more;
  const auto* h = reinterpret_cast<const unsigned char*>(buf_.data() + pos_);
  const std::uint64_t n = (std::uint64_t{h[4]} << 24) | (std::uint64_t{h[5]} << 16) |
                          (std::uint64_t{h[6]} << 8) | std::uint64_t{h[7]};
  if (n > max_) return error_ = Status::too_large;
  if (avail < kFrameHeaderSize + n) return Status::need_more;
  payload.assign(buf_, pos_ + kFrameHeaderSize, static_cast<std::size_t>(n));
  pos_ += kFrameHeaderSize + static_cast<std::size_t>(n);
  return Status::frame;
}

std::string_view to_string(FrameDecoder::Status s) {
  switch (s) {
    case FrameDecoder::Status::need_more: return "need_more";
    case FrameDecoder::Status::frame: return "frame";
    case FrameDecoder::Status::bad_magic: return "bad_magic";
    case FrameDecoder::Status::bad_version: return "bad_version";
    case FrameDecoder::Status::too_large: return "too_large";
  }
  return "unknown";
}

}  // namespace icart::api
