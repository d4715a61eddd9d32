#pragma once
/// @file The one strict reader of our JSON configuration files. A module
/// describes its settings as a JSON document of defaults; a user's file is
/// laid over it key by key. Every key the defaults do not have, and every
/// value whose type or size differs from its default's, is refused with the
/// key's full path named. What the file leaves out keeps its default, so
/// the merged document always has every key, with the defaults' types.
#include <stdexcept>
#include <string>
#include <string_view>

namespace icart::settings {

/// A refused configuration; what() names the source and the key.
class SettingsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Lays `user_json` over `defaults_json` (both JSON objects) and returns the
/// merged document as JSON text. `path` prefixes key names in messages
/// ("controller" gives 'controller.a'); `source` names the file. Rules:
/// - a key the defaults lack: "'k' is not a known key";
/// - an object where the default is one, recursively;
/// - numbers: an integer default takes integers only, a real takes any number;
/// - arrays keep their default's size, numbers only; a 3 x 3 matrix may be
///   given as its diagonal of 3 numbers.
/// Throws SettingsError, also for text that is not JSON.
std::string overlay(std::string_view defaults_json, std::string_view user_json, std::string_view source,
                    std::string_view path = "");

/// The text of a file; SettingsError "<path>: cannot be read" if it cannot.
std::string read_text_file(const std::string& path);

/// "<source>: '<key>' <what>", as every refusal reads.
[[noreturn]] void refuse(std::string_view source, std::string_view key, std::string_view what);

}  // namespace icart::settings
