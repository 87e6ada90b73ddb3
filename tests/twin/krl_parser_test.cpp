// The KRL front end: krl/'s program, programs in the style of public RSI and pick-and-place
// examples, and constructs outside the subset, each rejected with its file and line.
#include <string>

#include <gtest/gtest.h>

#include <binpick/twin/krl.hpp>

namespace binpick::twin::krl {
namespace {

const std::string kKrl = BINPICK_KRL_DIR;
const std::string kExamples = BINPICK_TESTS_DIR "/twin/krl";

std::string Joined(const std::vector<std::string>& lines) {
  std::string s;
  for (const auto& l : lines) s += l + "\n";
  return s;
}

TEST(KrlParser, TheProgramOfKrlParses) {
  const ParseResult src = ParseFile(kKrl + "/OrientedPickingWithScan.src");
  ASSERT_TRUE(src.Ok()) << Joined(src.errors);
  EXPECT_EQ(src.module.name, "ORIENTEDPICKINGWITHSCAN");
  EXPECT_EQ(src.module.routines.front().name, "ORIENTEDPICKINGWITHSCAN");
  // The main program, one routine per command, and the handshake's helpers and interrupts.
  EXPECT_EQ(src.module.routines.size(), 13u);
  EXPECT_GT(src.module.statements, 100);
  const ParseResult dat = ParseFile(kKrl + "/OrientedPickingWithScan.dat");
  ASSERT_TRUE(dat.Ok()) << Joined(dat.errors);
  EXPECT_TRUE(dat.module.is_data);
  EXPECT_GT(dat.module.data.size(), 20u);
}

TEST(KrlParser, ProgramsInTheStyleOfPublicExamplesParse) {
  for (const char* name : {"rsi_ethernet_example.src", "pick_and_place.src"}) {
    const ParseResult r = ParseFile(kExamples + "/" + name);
    EXPECT_TRUE(r.Ok()) << name << ":\n" << Joined(r.errors);
  }
  const ParseResult pp = ParseFile(kExamples + "/pick_and_place.src");
  ASSERT_EQ(pp.module.routines.size(), 2u);
  EXPECT_TRUE(pp.module.routines[1].function);
  EXPECT_EQ(pp.module.routines[1].return_type, "BOOL");
}

TEST(KrlParser, ConstructsOutsideTheSubsetAreNamedWithFileAndLine) {
  const std::string file = kExamples + "/unsupported.src";
  const ParseResult r = ParseFile(file);
  ASSERT_FALSE(r.Ok());
  const std::vector<std::string> expected = {
      file + ":4: 'CIRC' is not in the KRL subset the interpreter runs (PROTOCOL.md)",
      file + ":5: 'SPTP' is not in the KRL subset the interpreter runs (PROTOCOL.md)",
      file + ":6: 'GOTO' is not in the KRL subset the interpreter runs (PROTOCOL.md)",
      file + ":7: 'TRIGGER' is not in the KRL subset the interpreter runs (PROTOCOL.md)",
      file + ":8: expected THEN, found the end of the line",
      // The IF was not opened, so its ENDIF closes nothing.
      file + ":10: 'ENDIF' here does not close or continue anything open",
  };
  EXPECT_EQ(r.errors, expected) << Joined(r.errors);
}

TEST(KrlParser, SyntaxMistakesSayWhatWasExpected) {
  EXPECT_EQ(Parse("DEF a( )\n  x = \nEND\n", "m.src").errors,
            std::vector<std::string>{"m.src:2: expected a value, found the end of the line"});
  const std::vector<std::string> open_loop = {
      "m.src:4: 'END' here does not close or continue anything open",
      "m.src:5: the file ends before ENDLOOP", "m.src:5: the file ends before END"};
  EXPECT_EQ(Parse("DEF a( )\n  LOOP\n    HALT\nEND\n", "m.src").errors, open_loop);
  EXPECT_EQ(Parse("DEF a( )\n  DECL STRING s\nEND\n", "m.src").errors,
            std::vector<std::string>{"m.src:2: type STRING is not in the subset (INT REAL BOOL "
                                     "CHAR AXIS E6AXIS FRAME POS E6POS)"});
  EXPECT_EQ(Parse("DEF a( )\n  5\nEND\n", "m.src").errors,
            std::vector<std::string>{
                "m.src:2: a statement must assign or call; the end of the line follows the "
                "expression"});
  const std::vector<std::string> stray = {"m.src:2: unexpected character '?'",
                                          "m.src:2: unexpected '2' at the end of the statement"};
  EXPECT_EQ(Parse("DEF a( )\n  x = 1 ? 2\nEND\n", "m.src").errors, stray);
}

TEST(KrlParser, PrioritiesAreKrls) {
  // Comparisons bind last: a == b AND c parses as a == (b AND c).
  const ParseResult r = Parse("DEF a( )\n  x = a == b AND c\n  y = p : q * 2\nEND\n", "m.src");
  ASSERT_TRUE(r.Ok()) << Joined(r.errors);
  const Stmt& s = r.module.routines[0].body[0];
  EXPECT_EQ(s.value->name, "==");
  EXPECT_EQ(s.value->args[1]->name, "AND");
  const Stmt& g = r.module.routines[0].body[1];
  EXPECT_EQ(g.value->name, "*");  // (p : q) * 2
  EXPECT_EQ(g.value->args[0]->name, ":");
}

}  // namespace
}  // namespace binpick::twin::krl
