#include "core/numeric_table.h"

#include <gtest/gtest.h>

#include <sstream>

namespace cubreach::files {
namespace {

NumericTable Parse(const std::string& text, TableOptions options = {}) {
  std::istringstream in(text);
  return ParseNumericTable(in, "data.txt", options);
}

TEST(NumericTable, ReadsSpacesTabsCommasAndSkipsComments) {
  const NumericTable t = Parse("# header\n1 2\t3\n\n4,5 , 6\n% matlab comment\n-7e-1 +8 9\n");
  ASSERT_EQ(t.num_rows, 3);
  ASSERT_EQ(t.num_cols, 3);
  EXPECT_DOUBLE_EQ(t.at(1, 1), 5.0);
  EXPECT_DOUBLE_EQ(t.at(2, 0), -0.7);
  EXPECT_DOUBLE_EQ(t.at(2, 1), 8.0);
  EXPECT_EQ(t.source_lines, (std::vector<int>{2, 4, 6}));
}

void ExpectError(const std::string& text, int line, int column, const std::string& part,
                 TableOptions options = {}) {
  try {
    (void)Parse(text, options);
    FAIL() << "no error for: " << text;
  } catch (const TableError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.column(), column) << e.what();
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind("data.txt:", 0), 0u) << e.what();
  }
}

TEST(NumericTable, ErrorsNameLineAndColumn) {
  ExpectError("1 2\n3 nan\n", 2, 3, "'nan' is not a finite number");
  ExpectError("1 2\n3 inf\n", 2, 3, "not a finite number");
  ExpectError("1 2\n3 4x\n", 2, 3, "'4x' is not a number");
  ExpectError("1 2 3\n4 5\n", 2, 4, "row has 2 columns, but line 1 has 3");
  ExpectError("1 1e999\n", 1, 3, "out of range");
  ExpectError("1 2\n", 1, 4, "expected 3", TableOptions{.min_cols = 1, .exact_cols = 3});
  ExpectError("# nothing\n", 1, 0, "no data rows");
}

// Issue 16: a NUL byte printed raw inside "'...' is not a number"; a 50 MB junk value gave a
// 50 MB message.
TEST(NumericTable, ANulByteAndAHugeValueGetShortClearErrors) {
  ExpectError(std::string("1 2\n3 4\0\n", 9), 2, 4, "a NUL byte");
  const std::string junk(1 << 20, 'x');
  try {
    (void)Parse("1 " + junk + "\n");
    FAIL() << "no error";
  } catch (const TableError& e) {
    EXPECT_LT(std::string(e.what()).size(), 200u);
    EXPECT_NE(std::string(e.what()).find("(1048576 bytes)"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cubreach::files
