#include "server/api_keys.h"

#include <fstream>

namespace citypose::server {
namespace {

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// 0 when equal. Touches every byte of `key` whatever `presented` is; the loop length depends
// only on the key (which the attacker does not choose) and the result is accumulated without
// branches.
unsigned ConstantTimeDiff(std::string_view key, std::string_view presented) {
  volatile unsigned diff = static_cast<unsigned>(key.size() ^ presented.size());
  for (size_t i = 0; i < key.size(); ++i) {
    const unsigned char p =
        presented.empty() ? 0 : static_cast<unsigned char>(presented[i % presented.size()]);
    diff = diff | (static_cast<unsigned char>(key[i]) ^ p);
  }
  return diff;
}

}  // namespace

ApiKeys::ApiKeys(std::vector<std::string> keys) : keys_(std::move(keys)) {}

StatusOr<ApiKeys> ApiKeys::LoadFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot read API key file " + path);
  std::vector<std::string> keys;
  std::string line;
  while (std::getline(in, line)) {
    const std::string_view key = Trim(line);
    if (key.empty() || key.front() == '#') continue;
    keys.emplace_back(key);
  }
  if (keys.empty()) return InvalidArgumentError("API key file " + path + " holds no key");
  return ApiKeys(std::move(keys));
}

std::string_view ApiKeys::Presented(std::string_view authorization, std::string_view x_api_key) {
  authorization = Trim(authorization);
  // The scheme is case-insensitive (RFC 7235).
  if (authorization.size() > 7) {
    std::string scheme(authorization.substr(0, 7));
    for (char& c : scheme) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (scheme == "bearer ") return Trim(authorization.substr(7));
  }
  return Trim(x_api_key);
}

bool ApiKeys::Accepts(std::string_view presented) const {
  if (presented.empty()) return false;
  unsigned matched = 0;
  for (const std::string& key : keys_) {
    matched |= static_cast<unsigned>(ConstantTimeDiff(key, presented) == 0);
  }
  return matched != 0;
}

}  // namespace citypose::server
