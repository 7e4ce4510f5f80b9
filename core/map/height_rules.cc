#include "core/map/height_rules.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <string>

namespace citypose {
namespace {

constexpr double kMetresPerFoot = 0.3048;
constexpr double kMetresPerInch = 0.0254;

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }
bool IsDigit(char c) { return c >= '0' && c <= '9'; }

void SkipSpaces(std::string_view* s) {
  while (!s->empty() && IsSpace(s->front())) s->remove_prefix(1);
}

// The first value of a ';' list, trimmed: OSM separates multiple values with ';'.
std::string_view FirstValue(std::string_view text) {
  const size_t semicolon = text.find(';');
  if (semicolon != std::string_view::npos) text = text.substr(0, semicolon);
  SkipSpaces(&text);
  while (!text.empty() && IsSpace(text.back())) text.remove_suffix(1);
  return text;
}

// Consumes a decimal number ([+-] digits [. digits] or [+-] . digits) from the front of *s.
// No exponent: "1e2" is not a height anyone means. See the comma rule in height_rules.h.
std::optional<double> ConsumeNumber(std::string_view* s) {
  std::string number;
  size_t i = 0;
  if (i < s->size() && ((*s)[i] == '+' || (*s)[i] == '-')) {
    if ((*s)[i] == '-') number.push_back('-');
    ++i;
  }
  size_t digits = 0;
  while (i < s->size() && IsDigit((*s)[i])) {
    number.push_back((*s)[i++]);
    ++digits;
  }
  if (i < s->size() && (*s)[i] == '.') {
    number.push_back('.');
    ++i;
    while (i < s->size() && IsDigit((*s)[i])) {
      number.push_back((*s)[i++]);
      ++digits;
    }
  } else if (i < s->size() && (*s)[i] == ',' && digits > 0) {
    size_t fraction = 0;
    while (i + 1 + fraction < s->size() && IsDigit((*s)[i + 1 + fraction])) ++fraction;
    // "12,5" is a decimal comma; "1,200" may be a thousands separator: refuse to guess.
    if (fraction < 1 || fraction > 2) return std::nullopt;
    number.push_back('.');
    number.append(s->substr(i + 1, fraction));
    digits += fraction;
    i += 1 + fraction;
  }
  if (digits == 0) return std::nullopt;
  double value = 0.0;
  const auto [end, ec] = std::from_chars(number.data(), number.data() + number.size(), value);
  if (ec != std::errc() || end != number.data() + number.size() || !std::isfinite(value)) {
    return std::nullopt;
  }
  s->remove_prefix(i);
  return value;
}

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Metres per unit for a unit word; nullopt when unknown.
std::optional<double> UnitScale(std::string_view unit) {
  const std::string u = Lower(unit);
  if (u.empty() || u == "m" || u == "metre" || u == "metres" || u == "meter" || u == "meters") {
    return 1.0;
  }
  if (u == "ft" || u == "feet" || u == "foot" || u == "'") return kMetresPerFoot;
  if (u == "in" || u == "inch" || u == "inches" || u == "\"") return kMetresPerInch;
  return std::nullopt;
}

std::optional<double> Usable(std::optional<double> v, double min_inclusive, double max_inclusive,
                             bool allow_min, int* rejected) {
  if (!v) {
    ++*rejected;
    return std::nullopt;
  }
  const bool above_min = allow_min ? *v >= min_inclusive : *v > min_inclusive;
  if (!std::isfinite(*v) || !above_min || *v > max_inclusive) {
    ++*rejected;
    return std::nullopt;
  }
  return v;
}

}  // namespace

std::optional<double> ParseOsmLength(std::string_view text) {
  std::string_view s = FirstValue(text);
  const std::optional<double> first = ConsumeNumber(&s);
  if (!first) return std::nullopt;
  SkipSpaces(&s);
  // Feet and inches: 3'6", 3' 6", 3'6 (the closing inch mark is often forgotten).
  if (!s.empty() && s.front() == '\'') {
    std::string_view rest = s.substr(1);
    SkipSpaces(&rest);
    if (rest.empty()) return *first * kMetresPerFoot;
    if (rest.front() == '-' || rest.front() == '+') return std::nullopt;
    const std::optional<double> inches = ConsumeNumber(&rest);
    if (!inches) return std::nullopt;
    SkipSpaces(&rest);
    if (!rest.empty() && rest.front() == '"') rest.remove_prefix(1);
    SkipSpaces(&rest);
    if (!rest.empty()) return std::nullopt;
    // Feet are never negative in a valid value; a sign on the feet applies to the whole length.
    const double sign = *first < 0.0 || std::signbit(*first) ? -1.0 : 1.0;
    return *first * kMetresPerFoot + sign * *inches * kMetresPerInch;
  }
  const std::optional<double> scale = UnitScale(s);
  if (!scale) return std::nullopt;
  return *first * *scale;
}

std::optional<double> ParseOsmLevels(std::string_view text) {
  std::string_view s = FirstValue(text);
  const std::optional<double> value = ConsumeNumber(&s);
  SkipSpaces(&s);
  if (!value || !s.empty()) return std::nullopt;
  return value;
}

HeightRuleResult ApplyHeightRule(const HeightTags& tags, double floor_height_m,
                                 double default_height_m) {
  HeightRuleResult result;
  int& rejected = result.rejected_values;
  std::optional<double> height;
  if (tags.height) {
    height = Usable(ParseOsmLength(*tags.height), 0.0, kMaxPlausibleHeightM, false, &rejected);
    if (height) result.source = HeightSource::kHeightTag;
  }
  if (!height && tags.building_height) {
    height =
        Usable(ParseOsmLength(*tags.building_height), 0.0, kMaxPlausibleHeightM, false, &rejected);
    if (height) result.source = HeightSource::kBuildingHeightTag;
  }
  if (!height && tags.levels) {
    const std::optional<double> levels =
        Usable(ParseOsmLevels(*tags.levels), 0.0, kMaxPlausibleLevels, true, &rejected);
    double roof_levels = 0.0;
    if (tags.roof_levels) {
      roof_levels =
          Usable(ParseOsmLevels(*tags.roof_levels), 0.0, kMaxPlausibleLevels, true, &rejected)
              .value_or(0.0);
    }
    if (levels) {
      const double h = (*levels + roof_levels) * floor_height_m;
      if (h > 0.0 && h <= kMaxPlausibleHeightM) {
        height = h;
        result.source = HeightSource::kLevels;
      } else {
        ++rejected;
      }
    }
  }
  if (!height) {
    height = default_height_m;
    result.source = HeightSource::kDefault;
  }
  result.height_m = *height;

  std::optional<double> min_height;
  if (tags.min_height) {
    min_height =
        Usable(ParseOsmLength(*tags.min_height), 0.0, kMaxPlausibleHeightM, true, &rejected);
  }
  if (!min_height && tags.min_level) {
    const std::optional<double> min_level =
        Usable(ParseOsmLevels(*tags.min_level), 0.0, kMaxPlausibleLevels, true, &rejected);
    if (min_level) min_height = *min_level * floor_height_m;
  }
  if (min_height && *min_height >= result.height_m) {
    ++rejected;
    min_height.reset();
  }
  result.min_height_m = min_height.value_or(0.0);
  result.min_height_from_tags = min_height.has_value();
  return result;
}

}  // namespace citypose
