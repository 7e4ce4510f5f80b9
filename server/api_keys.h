#pragma once

// Optional API keys (--api-keys FILE): one key per line, blank lines and lines starting with '#'
// ignored, surrounding whitespace trimmed. A request presents a key as
// "Authorization: Bearer KEY" or "X-API-Key: KEY". The comparison takes the same time whichever
// key matches, how much of it matches, or whether any does, so timing reveals nothing about
// the configured keys.

#include <string>
#include <string_view>
#include <vector>

#include "core/base/status.h"

namespace citypose::server {

class ApiKeys {
 public:
  ApiKeys() = default;  // no keys: authentication is off
  explicit ApiKeys(std::vector<std::string> keys);

  // NotFound when the file is missing, InvalidArgument when it holds no key.
  static StatusOr<ApiKeys> LoadFile(const std::string& path);

  bool enabled() const { return !keys_.empty(); }
  size_t size() const { return keys_.size(); }

  // The key a request presents: the Bearer token of `authorization`, else `x_api_key`.
  static std::string_view Presented(std::string_view authorization, std::string_view x_api_key);

  // Constant-time with respect to the configured keys: every key is compared over its full
  // length, with no early exit.
  bool Accepts(std::string_view presented) const;

 private:
  std::vector<std::string> keys_;
};

}  // namespace citypose::server
