#include "server/multipart.h"

#include <gtest/gtest.h>

namespace citypose::server {
namespace {

std::string Body(const std::string& boundary) {
  return "--" + boundary +
         "\r\n"
         "Content-Disposition: form-data; name=\"request\"; filename=\"req.json\"\r\n"
         "Content-Type: application/json\r\n"
         "\r\n"
         "{\"a\": 1}\r\n"
         "--" +
         boundary +
         "\r\n"
         "content-disposition: form-data; name=image; filename=\"photo.jpg\"\r\n"
         "Content-Type: image/jpeg\r\n"
         "\r\n"
         "\xFF\xD8\r\n--not-the-boundary\r\n\xFF\xD9\r\n"
         "--" +
         boundary + "--\r\n";
}

TEST(MultipartTest, ParsesCurlStyleBody) {
  const std::string body = Body("------------------------d74496d66958873e");
  auto parts = ParseMultipart(body, "------------------------d74496d66958873e");
  ASSERT_TRUE(parts.ok()) << parts.status().ToString();
  ASSERT_EQ(parts->size(), 2u);
  EXPECT_EQ((*parts)[0].name, "request");
  EXPECT_EQ((*parts)[0].filename, "req.json");
  EXPECT_EQ((*parts)[0].content_type, "application/json");
  EXPECT_EQ((*parts)[0].body, "{\"a\": 1}");
  EXPECT_EQ((*parts)[1].name, "image");
  EXPECT_EQ((*parts)[1].filename, "photo.jpg");
  // Binary data with CRLF and a look-alike delimiter inside survives byte for byte.
  EXPECT_EQ((*parts)[1].body, "\xFF\xD8\r\n--not-the-boundary\r\n\xFF\xD9");
}

TEST(MultipartTest, PreambleEpilogueAndEmptyParts) {
  const std::string body =
      "this is a preamble\r\n--xyz\r\nContent-Disposition: form-data; name=\"empty\"\r\n\r\n"
      "\r\n--xyz \t\r\nContent-Disposition: form-data; name=\"b\"\r\n\r\nvalue\r\n--xyz--"
      "epilogue ignored";
  auto parts = ParseMultipart(body, "xyz");
  ASSERT_TRUE(parts.ok()) << parts.status().ToString();
  ASSERT_EQ(parts->size(), 2u);
  EXPECT_EQ((*parts)[0].body, "");
  EXPECT_EQ((*parts)[1].name, "b");
  EXPECT_EQ((*parts)[1].body, "value");
}

TEST(MultipartTest, MalformedBodiesAreErrors) {
  const std::string good = Body("b0undary");
  const std::vector<std::string> bad = {
      "",
      "no delimiter at all",
      good.substr(0, good.size() - 10),  // truncated upload: no close delimiter
      good.substr(0, 60),                // truncated inside the first part's headers
      "--b0undary\r\nContent-Type: text/plain\r\n\r\nx\r\n--b0undary--",  // no name
      "--b0undary\r\nContent-Disposition: attachment; name=\"a\"\r\n\r\nx\r\n--b0undary--",
      "--b0undary\r\nContent-Disposition: form-data; name=\"a\r\n\r\nx\r\n--b0undary--",
      "--b0undary\r\nbroken header\r\n\r\nx\r\n--b0undary--",
      "--b0undaryX\r\n",
  };
  for (const std::string& body : bad) {
    auto parts = ParseMultipart(body, "b0undary");
    EXPECT_FALSE(parts.ok()) << body;
    if (!parts.ok()) {
      EXPECT_EQ(parts.status().code(), StatusCode::kInvalidArgument);
    }
  }
}

TEST(MultipartTest, EnforcesLimits) {
  std::string body;
  for (int i = 0; i < 20; ++i) {
    body += "--b\r\nContent-Disposition: form-data; name=\"p" + std::to_string(i) + "\"\r\n\r\nx\r\n";
  }
  body += "--b--\r\n";
  EXPECT_FALSE(ParseMultipart(body, "b").ok());
  MultipartLimits limits;
  limits.max_parts = 32;
  EXPECT_TRUE(ParseMultipart(body, "b", limits).ok());

  const std::string big_header = "--b\r\nContent-Disposition: form-data; name=\"a\"\r\nX: " +
                                 std::string(10000, 'y') + "\r\n\r\nx\r\n--b--";
  EXPECT_FALSE(ParseMultipart(big_header, "b").ok());
}

TEST(MultipartTest, BoundaryFromContentType) {
  EXPECT_EQ(MultipartBoundary("multipart/form-data; boundary=abc"), "abc");
  EXPECT_EQ(MultipartBoundary("Multipart/Form-Data;BOUNDARY=\"a b;c\""), "a b;c");
  EXPECT_EQ(MultipartBoundary("multipart/form-data; charset=utf-8; boundary=----x"), "----x");
  EXPECT_EQ(MultipartBoundary("multipart/form-data"), std::nullopt);
  EXPECT_EQ(MultipartBoundary("multipart/form-data; boundary="), std::nullopt);
  EXPECT_EQ(MultipartBoundary("multipart/form-data; boundary=" + std::string(71, 'a')),
            std::nullopt);
  EXPECT_EQ(MultipartBoundary("multipart/mixed; boundary=abc"), std::nullopt);
  EXPECT_EQ(MultipartBoundary("application/json"), std::nullopt);
  EXPECT_EQ(MediaType(" Application/JSON ; charset=utf-8"), "application/json");
}

}  // namespace
}  // namespace citypose::server
