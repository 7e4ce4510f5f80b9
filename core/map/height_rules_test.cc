#include "core/map/height_rules.h"

#include <gtest/gtest.h>

#include <cctype>
#include <optional>
#include <string>

namespace citypose {
namespace {

struct LengthCase {
  const char* text;
  std::optional<double> metres;
};

class ParseOsmLengthTest : public ::testing::TestWithParam<LengthCase> {};

TEST_P(ParseOsmLengthTest, Parses) {
  const LengthCase& c = GetParam();
  const std::optional<double> got = ParseOsmLength(c.text);
  if (!c.metres) {
    EXPECT_FALSE(got.has_value()) << '"' << c.text << "\" gave " << got.value_or(0.0);
  } else {
    ASSERT_TRUE(got.has_value()) << '"' << c.text << "\" did not parse";
    EXPECT_NEAR(*got, *c.metres, 1e-9) << '"' << c.text << '"';
  }
}

INSTANTIATE_TEST_SUITE_P(
    Table, ParseOsmLengthTest,
    ::testing::Values(
        LengthCase{"12", 12.0}, LengthCase{"12.5", 12.5}, LengthCase{" 12.5 ", 12.5},
        LengthCase{"12 m", 12.0}, LengthCase{"12m", 12.0}, LengthCase{"12 M", 12.0},
        LengthCase{"12 metres", 12.0}, LengthCase{"12 meters", 12.0}, LengthCase{".5", 0.5},
        LengthCase{"12.", 12.0}, LengthCase{"+7", 7.0}, LengthCase{"40 ft", 40 * 0.3048},
        LengthCase{"40ft", 40 * 0.3048}, LengthCase{"40 feet", 40 * 0.3048},
        LengthCase{"40'", 40 * 0.3048}, LengthCase{"3'6\"", 3 * 0.3048 + 6 * 0.0254},
        LengthCase{"3' 6\"", 3 * 0.3048 + 6 * 0.0254}, LengthCase{"3'6", 3 * 0.3048 + 6 * 0.0254},
        LengthCase{"18 in", 18 * 0.0254}, LengthCase{"12.5;13", 12.5},
        LengthCase{"12 m;15 m", 12.0}, LengthCase{"12,5", 12.5}, LengthCase{"12,75 m", 12.75},
        // Negative numbers parse; ApplyHeightRule rejects them.
        LengthCase{"-3", -3.0},
        LengthCase{"1,200", std::nullopt},  // maybe a thousands separator: refuse to guess
        LengthCase{"1,2,3", std::nullopt}, LengthCase{"", std::nullopt},
        LengthCase{"   ", std::nullopt}, LengthCase{"abc", std::nullopt},
        LengthCase{"approx 10", std::nullopt}, LengthCase{"10-12", std::nullopt},
        LengthCase{"1e3", std::nullopt}, LengthCase{"nan", std::nullopt},
        LengthCase{"inf", std::nullopt}, LengthCase{"12 km", std::nullopt},
        LengthCase{"12 m tall", std::nullopt}, LengthCase{"3'x", std::nullopt},
        LengthCase{";12", std::nullopt}));

TEST(ParseOsmLevelsTest, Parses) {
  EXPECT_EQ(ParseOsmLevels("3"), 3.0);
  EXPECT_EQ(ParseOsmLevels(" 2.5 "), 2.5);
  EXPECT_EQ(ParseOsmLevels("4;5"), 4.0);
  EXPECT_EQ(ParseOsmLevels("-1"), -1.0);
  EXPECT_FALSE(ParseOsmLevels("3 m").has_value());
  EXPECT_FALSE(ParseOsmLevels("three").has_value());
  EXPECT_FALSE(ParseOsmLevels("").has_value());
}

struct RuleCase {
  const char* name;
  HeightTags tags;
  double height_m;
  double min_height_m;
  HeightSource source;
  int rejected;
};

class ApplyHeightRuleTest : public ::testing::TestWithParam<RuleCase> {};

TEST_P(ApplyHeightRuleTest, FollowsTheDocumentedRule) {
  const RuleCase& c = GetParam();
  const HeightRuleResult r = ApplyHeightRule(c.tags, 3.0, 9.0);
  EXPECT_NEAR(r.height_m, c.height_m, 1e-9) << c.name;
  EXPECT_NEAR(r.min_height_m, c.min_height_m, 1e-9) << c.name;
  EXPECT_EQ(r.source, c.source) << c.name;
  EXPECT_EQ(r.rejected_values, c.rejected) << c.name;
}

HeightTags Tags(std::optional<std::string_view> height,
                std::optional<std::string_view> building_height,
                std::optional<std::string_view> levels,
                std::optional<std::string_view> roof_levels = std::nullopt,
                std::optional<std::string_view> min_height = std::nullopt,
                std::optional<std::string_view> min_level = std::nullopt) {
  return HeightTags{height, building_height, levels, roof_levels, min_height, min_level};
}

constexpr auto kNone = std::nullopt;
using HS = HeightSource;

INSTANTIATE_TEST_SUITE_P(
    Table, ApplyHeightRuleTest,
    ::testing::Values(
        RuleCase{"nothing", Tags(kNone, kNone, kNone), 9.0, 0.0, HS::kDefault, 0},
        RuleCase{"height", Tags("20", "30", "2"), 20.0, 0.0, HS::kHeightTag, 0},
        RuleCase{"height in feet", Tags("40 ft", kNone, kNone), 12.192, 0.0, HS::kHeightTag, 0},
        RuleCase{"building:height", Tags(kNone, "15 m", "2"), 15.0, 0.0, HS::kBuildingHeightTag, 0},
        RuleCase{"bad height falls to building:height", Tags("tall", "15", kNone), 15.0, 0.0,
                 HS::kBuildingHeightTag, 1},
        RuleCase{"negative height falls to levels", Tags("-5", kNone, "4"), 12.0, 0.0, HS::kLevels,
                 1},
        RuleCase{"zero height falls through", Tags("0", kNone, kNone), 9.0, 0.0, HS::kDefault, 1},
        RuleCase{"absurd height falls through", Tags("1500", kNone, "4", "1"), 15.0, 0.0,
                 HS::kLevels, 1},
        RuleCase{"non-finite height falls through", Tags("nan", "inf", kNone), 9.0, 0.0,
                 HS::kDefault, 2},
        RuleCase{"levels", Tags(kNone, kNone, "5"), 15.0, 0.0, HS::kLevels, 0},
        RuleCase{"levels + roof levels", Tags(kNone, kNone, "4", "1"), 15.0, 0.0, HS::kLevels, 0},
        RuleCase{"fractional levels", Tags(kNone, kNone, "2.5"), 7.5, 0.0, HS::kLevels, 0},
        RuleCase{"bad roof levels count 0", Tags(kNone, kNone, "4", "x"), 12.0, 0.0, HS::kLevels,
                 1},
        RuleCase{"roof levels alone are not enough", Tags(kNone, kNone, kNone, "2"), 9.0, 0.0,
                 HS::kDefault, 0},
        RuleCase{"zero levels + roof", Tags(kNone, kNone, "0", "1"), 3.0, 0.0, HS::kLevels, 0},
        RuleCase{"zero levels", Tags(kNone, kNone, "0"), 9.0, 0.0, HS::kDefault, 1},
        RuleCase{"absurd levels", Tags(kNone, kNone, "500"), 9.0, 0.0, HS::kDefault, 1},
        RuleCase{"min_height", Tags("10", kNone, kNone, kNone, "3"), 10.0, 3.0, HS::kHeightTag, 0},
        RuleCase{"min_height beats min_level", Tags("20", kNone, kNone, kNone, "4", "2"), 20.0, 4.0,
                 HS::kHeightTag, 0},
        RuleCase{"min_level", Tags(kNone, kNone, "5", kNone, kNone, "2"), 15.0, 6.0, HS::kLevels,
                 0},
        RuleCase{"bad min_height falls to min_level", Tags(kNone, kNone, "5", kNone, "low", "1"),
                 15.0, 3.0, HS::kLevels, 1},
        RuleCase{"negative min_level ignored", Tags(kNone, kNone, "5", kNone, kNone, "-1"), 15.0,
                 0.0, HS::kLevels, 1},
        RuleCase{"min above top ignored", Tags("10", kNone, kNone, kNone, "12"), 10.0, 0.0,
                 HS::kHeightTag, 1}),
    [](const ::testing::TestParamInfo<RuleCase>& param_info) {
      std::string name = param_info.param.name;
      for (char& ch : name) {
        if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
      }
      return name;
    });

TEST(ApplyHeightRuleTest, UsesTheConfiguredFloorAndDefaultHeights) {
  const HeightRuleResult levels = ApplyHeightRule(Tags(kNone, kNone, "4"), 2.5, 6.0);
  EXPECT_DOUBLE_EQ(levels.height_m, 10.0);
  const HeightRuleResult none = ApplyHeightRule(Tags(kNone, kNone, kNone), 2.5, 6.0);
  EXPECT_DOUBLE_EQ(none.height_m, 6.0);
  EXPECT_EQ(none.source, HeightSource::kDefault);
}

TEST(ApplyHeightRuleTest, ReportsWhetherMinHeightCameFromTags) {
  EXPECT_TRUE(ApplyHeightRule(Tags("10", kNone, kNone, kNone, "0"), 3, 9).min_height_from_tags);
  EXPECT_FALSE(ApplyHeightRule(Tags("10", kNone, kNone), 3, 9).min_height_from_tags);
}

}  // namespace
}  // namespace citypose
