#include "server/api_keys.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace citypose::server {
namespace {

TEST(ApiKeysTest, AcceptsOnlyConfiguredKeys) {
  const ApiKeys keys({"alpha-123", "beta-4567890"});
  EXPECT_TRUE(keys.enabled());
  EXPECT_TRUE(keys.Accepts("alpha-123"));
  EXPECT_TRUE(keys.Accepts("beta-4567890"));
  EXPECT_FALSE(keys.Accepts(""));
  EXPECT_FALSE(keys.Accepts("alpha-12"));
  EXPECT_FALSE(keys.Accepts("alpha-1234"));
  EXPECT_FALSE(keys.Accepts("alpha-123alpha-123"));  // a repeat of a key is not the key
  EXPECT_FALSE(keys.Accepts("ALPHA-123"));
  EXPECT_FALSE(ApiKeys().enabled());
}

TEST(ApiKeysTest, ReadsBearerOrXApiKey) {
  EXPECT_EQ(ApiKeys::Presented("Bearer abc", ""), "abc");
  EXPECT_EQ(ApiKeys::Presented("bearer   abc ", "zzz"), "abc");
  EXPECT_EQ(ApiKeys::Presented("", " k "), "k");
  EXPECT_EQ(ApiKeys::Presented("Basic Zm9vOmJhcg==", "k"), "k");
}

TEST(ApiKeysTest, LoadsAFile) {
  const std::string path =
      ::testing::TempDir() + "/citypose_keys_" + std::to_string(::getpid()) + ".txt";
  {
    std::ofstream out(path);
    out << "# comment\n\n  key-one  \r\nkey-two\n";
  }
  auto keys = ApiKeys::LoadFile(path);
  ASSERT_TRUE(keys.ok()) << keys.status().ToString();
  EXPECT_EQ(keys->size(), 2u);
  EXPECT_TRUE(keys->Accepts("key-one"));
  EXPECT_TRUE(keys->Accepts("key-two"));
  {
    std::ofstream out(path);
    out << "# nothing\n";
  }
  EXPECT_EQ(ApiKeys::LoadFile(path).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ApiKeys::LoadFile(path + ".missing").status().code(), StatusCode::kNotFound);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace citypose::server
