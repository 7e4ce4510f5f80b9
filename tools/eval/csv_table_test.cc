#include "tools/eval/csv_table.h"

#include <gtest/gtest.h>

namespace citypose::eval {
namespace {

TEST(ParseCsv, ReadsQuotedFieldsWithCommasQuotesAndLineBreaks) {
  StatusOr<CsvTable> t =
      ParseCsv("scene,status,message\r\na,OK,\"one, two\"\nb,ERR,\"say \"\"hi\"\"\nthere\"\n");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_EQ(t->rows.size(), 2u);
  EXPECT_EQ(t->rows[0][2], "one, two");
  EXPECT_EQ(t->rows[1][2], "say \"hi\"\nthere");
  EXPECT_EQ(t->Column("status"), std::optional<size_t>(1));
  EXPECT_EQ(t->Column("absent"), std::nullopt);
}

TEST(ParseCsv, PadsShortRowsAndRejectsLongOnesAndOpenQuotes) {
  StatusOr<CsvTable> t = ParseCsv("a,b,c\n1,2\n");
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->rows[0], (std::vector<std::string>{"1", "2", ""}));
  EXPECT_FALSE(ParseCsv("a,b\n1,2,3\n").ok());
  EXPECT_FALSE(ParseCsv("a,b\n1,\"2\n").ok());
  EXPECT_FALSE(ParseCsv("").ok());
  EXPECT_FALSE(ReadCsvFile("/nonexistent/eval.csv").ok());
}

}  // namespace
}  // namespace citypose::eval
