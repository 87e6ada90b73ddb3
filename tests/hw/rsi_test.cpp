// The RSI messages: PROTOCOL.md's example documents, the quirks working drivers report (TYPE or
// Type, an empty first frame, CR LF, partial and double reads), malformed input, and a seeded
// mutation fuzzer over the parser and the framer.
#include <chrono>
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include <binpick/hw/rsi.hpp>

namespace binpick::hw::rsi {
namespace {

// PROTOCOL.md's <Rob>, as written there (comments and all).
const std::string kRob = R"(<Rob Type="KUKA">
  <RIst X="812.31" Y="-20.05" Z="402.10" A="180.00" B="0.00" C="180.00"/>   <!-- actual TCP pose, mm/deg -->
  <AIPos A1="0.0" A2="-90.0" A3="90.0" A4="0.0" A5="90.0" A6="0.0"/>       <!-- actual axes, deg -->
  <Stat Flag="6" Vac="1"/>     <!-- $SEN_PREA[8] status, vacuum switch input -->
  <Delay D="0"/>               <!-- late answers counted by the controller -->
  <IPOC>4208151</IPOC>
</Rob>)";

const std::string kSen = R"(<Sen Type="ImFree">
  <Cmd X="812.3" Y="-20.0" Z="402.1" A="180.0" B="0.0" C="180.0" P="270.0" V="50.0" Flag="5"/>
  <IPOC>4208151</IPOC>
</Sen>)";

TEST(Rsi, ParsesTheProtocolsRobDocument) {
  RobFrame f;
  ASSERT_EQ(ParseRob(kRob, &f), ParseStatus::kOk);
  EXPECT_DOUBLE_EQ(f.pose[0], 812.31);
  EXPECT_DOUBLE_EQ(f.pose[1], -20.05);
  EXPECT_DOUBLE_EQ(f.pose[5], 180.0);
  EXPECT_TRUE(f.has_axes);
  EXPECT_DOUBLE_EQ(f.axes_deg[1], -90.0);
  EXPECT_EQ(f.status, 6);
  EXPECT_TRUE(f.vacuum);
  EXPECT_EQ(f.late, 0);
  EXPECT_EQ(f.ipoc, 4208151u);
}

TEST(Rsi, ParsesTheProtocolsSenDocument) {
  SenFrame f;
  ASSERT_EQ(ParseSen(kSen, &f), ParseStatus::kOk);
  EXPECT_DOUBLE_EQ(f.pose[2], 402.1);
  EXPECT_EQ(f.command, 5);
  EXPECT_DOUBLE_EQ(f.parameter, 270.0);
  EXPECT_DOUBLE_EQ(f.speed, 50.0);
  EXPECT_EQ(f.ipoc, 4208151u);
}

TEST(Rsi, TakesTheSpellingsAndNumberFormsOfOtherStacks) {
  // TYPE in capitals, single quotes, a REAL status "6.0000", spaces around '='.
  const std::string doc =
      "<Rob TYPE='KUKA'><RIst X = '1' Y='2' Z='3' A='4' B='5' C='6'/><Stat Flag='6.0000' "
      "Vac='0'/><IPOC>7</IPOC></Rob>";
  RobFrame f;
  ASSERT_EQ(ParseRob(doc, &f), ParseStatus::kOk);
  EXPECT_EQ(f.status, 6);
  EXPECT_FALSE(f.vacuum);
  EXPECT_FALSE(f.has_axes);  // optional
  EXPECT_EQ(f.ipoc, 7u);
}

TEST(Rsi, TheEmptyFirstFrameIsEmptyNotAnError) {
  RobFrame f;
  EXPECT_EQ(ParseRob("<Rob Type=\"KUKA\"></Rob>", &f), ParseStatus::kEmpty);
  EXPECT_EQ(ParseRob("<Rob Type=\"KUKA\"/>", &f), ParseStatus::kEmpty);
}

TEST(Rsi, MalformedDocumentsSayWhat) {
  RobFrame f;
  EXPECT_EQ(ParseRob("<Sen><IPOC>1</IPOC></Sen>", &f), ParseStatus::kNotDocument);
  EXPECT_EQ(ParseRob("<Robot><IPOC>1</IPOC></Robot>", &f), ParseStatus::kNotDocument);
  EXPECT_EQ(ParseRob("<Rob><RIst X=\"1/></Rob>", &f), ParseStatus::kBadAttribute);
  EXPECT_EQ(ParseRob("<Rob><RIst X=1/></Rob>", &f), ParseStatus::kBadAttribute);
  EXPECT_EQ(ParseRob("<Rob><RIst X=\"nan\" Y=\"0\" Z=\"0\" A=\"0\" B=\"0\" C=\"0\"/>"
                     "<Stat Flag=\"0\"/><IPOC>1</IPOC></Rob>",
                     &f),
            ParseStatus::kBadNumber);
  EXPECT_EQ(ParseRob("<Rob><RIst X=\"1e999\" Y=\"0\" Z=\"0\" A=\"0\" B=\"0\" C=\"0\"/>"
                     "<Stat Flag=\"0\"/><IPOC>1</IPOC></Rob>",
                     &f),
            ParseStatus::kBadNumber);
  EXPECT_EQ(ParseRob("<Rob><RIst X=\"1\" Y=\"0\" Z=\"0\" A=\"0\" B=\"0\" C=\"0\"/>"
                     "<Stat Flag=\"6.5\"/><IPOC>1</IPOC></Rob>",
                     &f),
            ParseStatus::kBadNumber);
  EXPECT_EQ(ParseRob("<Rob><Stat Flag=\"0\"/><IPOC>12x</IPOC></Rob>", &f), ParseStatus::kBadNumber);
  EXPECT_EQ(ParseRob("<Rob><Stat Flag=\"0\"/><IPOC>12</IPOC></Rob>", &f), ParseStatus::kMissing);
  EXPECT_EQ(ParseRob("<Rob><RIst X=\"1\" Y=\"2\"/><Stat Flag=\"0\"/><IPOC>1</IPOC></Rob>", &f),
            ParseStatus::kMissing);
}

TEST(Rsi, FormattedDocumentsParseBackToTheSameValues) {
  RobFrame r;
  r.pose = {812.3125, -20.05, 402.1, 180, -0.5, 179.25};
  r.axes_deg = {1, -90, 90, 0, 90, -3.5};
  r.status = 8;
  r.vacuum = true;
  r.late = 2;
  r.ipoc = 123456789012ull;
  char text[1024];
  const std::size_t n = FormatRob(r, text);
  ASSERT_GT(n, 0u);
  EXPECT_EQ(std::string_view(text, n).substr(n - 2), "\r\n");
  RobFrame back;
  ASSERT_EQ(ParseRob(std::string_view(text, n), &back), ParseStatus::kOk);
  EXPECT_EQ(back.pose, r.pose);
  EXPECT_EQ(back.axes_deg, r.axes_deg);
  EXPECT_EQ(back.status, 8);
  EXPECT_TRUE(back.vacuum);
  EXPECT_EQ(back.late, 2);
  EXPECT_EQ(back.ipoc, r.ipoc);

  SenFrame s;
  s.pose = {1.5, 2.25, 3, 4, 5, 6};
  s.command = 7;
  s.parameter = 50;
  s.speed = 100;
  s.ipoc = 42;
  const std::size_t m = FormatSen(s, text);
  SenFrame sb;
  ASSERT_EQ(ParseSen(std::string_view(text, m), &sb), ParseStatus::kOk);
  EXPECT_EQ(sb.pose, s.pose);
  EXPECT_EQ(sb.command, 7);
  EXPECT_EQ(sb.ipoc, 42u);
  // Too small a buffer: nothing, not a cut document.
  char tiny[40];
  EXPECT_EQ(FormatSen(s, tiny), 0u);
}

TEST(RsiFramer, CutsAStreamIntoDocumentsAcrossSplitAndDoubleReads) {
  Framer framer("</Rob>");
  // An empty first frame, CR LF, then two documents in one read, the third split in three.
  const std::string stream = "<Rob Type=\"KUKA\"></Rob>\r\n" + kRob + "\r\n" + kRob + kRob;
  const std::size_t cut1 = 10;
  const std::size_t cut2 = stream.size() - kRob.size() / 2;
  ASSERT_TRUE(framer.Append({stream.data(), cut1}));
  EXPECT_FALSE(framer.Next());
  ASSERT_TRUE(framer.Append({stream.data() + cut1, cut2 - cut1}));
  int docs = 0, empty = 0;
  while (auto doc = framer.Next()) {
    RobFrame f;
    const ParseStatus s = ParseRob(*doc, &f);
    docs += s == ParseStatus::kOk;
    empty += s == ParseStatus::kEmpty;
  }
  EXPECT_EQ(docs, 2);
  EXPECT_EQ(empty, 1);
  EXPECT_GT(framer.Pending(), 0u);  // half of the last document
  ASSERT_TRUE(framer.Append({stream.data() + cut2, stream.size() - cut2}));
  auto last = framer.Next();
  ASSERT_TRUE(last);
  RobFrame f;
  EXPECT_EQ(ParseRob(*last, &f), ParseStatus::kOk);
  EXPECT_FALSE(framer.Next());
  EXPECT_EQ(framer.Pending(), 0u);
}

TEST(RsiFramer, GarbageLongerThanTheBufferIsDroppedAndCounted) {
  Framer framer("</Rob>", 256);
  const std::string junk(300, 'x');
  EXPECT_FALSE(framer.Append(junk));
  EXPECT_EQ(framer.Overflows(), 1u);
  EXPECT_EQ(framer.Pending(), 0u);
  // It recovers: the next document frames.
  ASSERT_TRUE(framer.Append(std::string_view("<Rob><IPOC>1</IPOC></Rob>")));
  EXPECT_TRUE(framer.Next());
}

// Seeded mutations of valid documents, fed to the framer in random chunks and parsed, for a
// bounded time: nothing may crash or hang, every verdict is one of the statuses, and what parses
// as ok carries an IPOC and finite values.
TEST(RsiFuzz, MutatedStreamsNeverCrashTheFramerOrTheParser) {
  std::mt19937_64 rng(20261212);
  const std::string seeds[] = {kRob, kSen, "<Rob Type=\"KUKA\"></Rob>\r\n",
                               "<Rob><RIst X='1' Y='2' Z='3' A='4' B='5' C='6'/><Stat Flag='1' "
                               "Vac='1'/><IPOC>99</IPOC></Rob>"};
  const std::string alphabet = "<>/=\"' \r\nRobSenIPOCRIstStatFlagVac0123456789.-+eE";
  Framer framer("</Rob>", 4096);
  const auto start = std::chrono::steady_clock::now();
  std::uint64_t documents = 0, ok = 0, iterations = 0;
  while (std::chrono::steady_clock::now() - start < std::chrono::seconds(2) &&
         iterations < 400000) {
    ++iterations;
    std::string s = seeds[rng() % 4];
    const int mutations = static_cast<int>(rng() % 6);
    for (int k = 0; k < mutations && !s.empty(); ++k) {
      const std::size_t at = rng() % s.size();
      switch (rng() % 5) {
        case 0:
          s[at] = static_cast<char>(rng() % 256);
          break;
        case 1:
          s.insert(at, 1, alphabet[rng() % alphabet.size()]);
          break;
        case 2:
          s.erase(at, 1 + rng() % 8);
          break;
        case 3:
          s.resize(at);  // truncated mid-document
          break;
        default:
          s.insert(at, s.substr(rng() % s.size(), rng() % 40));  // a repeated piece
      }
    }
    std::size_t i = 0;
    while (i < s.size()) {
      const std::size_t chunk = std::min<std::size_t>(s.size() - i, 1 + rng() % 200);
      framer.Append({s.data() + i, chunk});
      i += chunk;
      while (auto doc = framer.Next()) {
        ++documents;
        RobFrame f;
        const ParseStatus st = ParseRob(*doc, &f);
        ASSERT_LE(static_cast<int>(st), static_cast<int>(ParseStatus::kMissing));
        if (st == ParseStatus::kOk) {
          ++ok;
          ASSERT_TRUE(f.has_ipoc && f.has_pose && f.has_status);
          for (double v : f.pose) ASSERT_TRUE(std::isfinite(v));
        }
      }
    }
    SenFrame sf;
    const ParseStatus ss = ParseSen(s, &sf);
    ASSERT_LE(static_cast<int>(ss), static_cast<int>(ParseStatus::kMissing));
  }
  EXPECT_GT(iterations, 10000u);
  EXPECT_GT(documents, 1000u);
  EXPECT_GT(ok, 100u);  // the mutations leave some documents whole
  std::printf("fuzz: %llu streams, %llu documents framed, %llu parsed ok\n",
              static_cast<unsigned long long>(iterations),
              static_cast<unsigned long long>(documents), static_cast<unsigned long long>(ok));
}

}  // namespace
}  // namespace binpick::hw::rsi
