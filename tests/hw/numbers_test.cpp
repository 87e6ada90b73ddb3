// The one number parser (hw/numbers.hpp): decimal numbers only, finite, in range, never saturated.
#include <gtest/gtest.h>

#include <binpick/hw/numbers.hpp>

namespace binpick {
namespace {

TEST(Numbers, RealsAreDecimalAndFiniteAndInRange) {
  for (const char* ok : {"0", "-0", "+1.5", ".5", "5.", "1e3", "-2.5E-3", "123456789"})
    EXPECT_TRUE(ParseReal(ok)) << ok;
  EXPECT_EQ(*ParseReal("-2.5e-3"), -2.5e-3);
  for (const char* bad :
       {"",    " 1",    "1 ", "nan", "NaN", "-nan", "inf", "-Infinity", "1e400", "-1e400", "0x10",
        "1,5", "1.5.2", "e5", "1e",  "1e+", "--1",  "+-1", "3abc",      "1e5x",  "\x01"}) {
    const Result<double> r = ParseReal(bad);
    EXPECT_FALSE(r) << "'" << bad << "'";
    if (!r) {
      EXPECT_FALSE(r.Error().empty());
    }
  }
  const Result<double> out = ParseReal("1e20", -720, 720, "deg");
  ASSERT_FALSE(out);
  EXPECT_EQ(out.Error(), "'1e20' deg is outside -720 to 720 deg");
  EXPECT_TRUE(ParseReal("720", -720, 720, "deg"));
}

TEST(Numbers, IntegersAreWrittenAsIntegersAndNeverSaturate) {
  EXPECT_EQ(*ParseInteger("-42"), -42);
  EXPECT_EQ(*ParseInteger("+7", 0, 10), 7);
  for (const char* bad :
       {"", "1.0", "1e3", "9223372036854775808", "-9223372036854775809", "0x1f", "12 ", "nan"})
    EXPECT_FALSE(ParseInteger(bad)) << "'" << bad << "'";
  EXPECT_FALSE(ParseInteger("11", 0, 10));
  EXPECT_EQ(*ParseUnsigned("18446744073709551615"), 18446744073709551615ull);
  for (const char* bad : {"-1", "-0", "18446744073709551616", "1e23", "", "4.0"})
    EXPECT_FALSE(ParseUnsigned(bad)) << "'" << bad << "'";
  const Result<std::uint64_t> negative = ParseUnsigned("-1");
  ASSERT_FALSE(negative);
  EXPECT_NE(negative.Error().find("negative"), std::string::npos) << negative.Error();
}

TEST(Numbers, MessagesQuoteTheTextAndShowUnprintableBytes) {
  const Result<double> r = ParseReal(std::string("1\x07", 2));
  ASSERT_FALSE(r);
  EXPECT_NE(r.Error().find("'1\\x07'"), std::string::npos) << r.Error();
  EXPECT_EQ(FormatNumber(0.1), "0.1");
  EXPECT_EQ(FormatNumber(1e9), "1000000000");
}

}  // namespace
}  // namespace binpick
