// The KRL front end: krl/'s program, programs in the style of public RSI and pick-and-place
// examples, and constructs outside the subset, each rejected with its file and line.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include <binpick/krl/krl.hpp>

namespace binpick::krl {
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
  EXPECT_EQ(src.module.routines.size(), 14u);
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

// What real KRC programs carry and the front end once refused: a byte-order mark, bit and hex
// literals, an omitted optional argument, an open-array parameter, CONTINUE, the standard INI
// fold with the IR_STOPM interrupt, ENUM / STRUC / EXT / SIGNAL declarations.
TEST(KrlParser, OrdinaryKrlOfRealControllersParsesAndResolves) {
  const std::string src =
      "\xEF\xBB\xBF&ACCESS RVP\r\nDEF prog( )\r\n"
      "DECL INT bits, i\r\nDECL REAL v[3]\r\nDECL RSIERR ret\r\nDECL MODE m\r\n"
      "DECL PAIR p\r\nEXT HELPER(REAL[] :OUT, INT :IN)\r\n"
      ";FOLD INI\r\n  ;FOLD BASISTECH INI\r\n"
      "    GLOBAL INTERRUPT DECL 3 WHEN $STOPMESS==TRUE DO IR_STOPM ( )\r\n"
      "    INTERRUPT ON 3\r\n    BAS (#INITMOV,0 )\r\n  ;ENDFOLD (BASISTECH INI)\r\n"
      ";ENDFOLD (INI)\r\n"
      "bits = 'B0101' + 'H1F'\r\nm = #FAST\r\np.n = 2\r\np.on = TRUE\r\n"
      "HELPER(v[], 3)\r\nSCALE(v[], , 2.0)\r\nCONTINUE\r\nLAMP = TRUE\r\n"
      "ret = ST_OFF()\r\nIF ret <> #RSIOK THEN\r\n  HALT\r\nENDIF\r\nEND\r\n"
      "DEF SCALE(x[] :OUT, n :IN, f :IN)\r\nDECL REAL x[], f\r\nDECL INT n, i\r\n"
      "FOR i = 1 TO 3\r\n  x[i] = x[i] * f\r\nENDFOR\r\nEND\r\n";
  const ParseResult r = Parse(src, "prog.src");
  ASSERT_TRUE(r.Ok()) << Joined(r.errors);
  const Block& body = r.module.routines[0].body;
  EXPECT_EQ(body[3].value->args[0]->number, 5);   // 'B0101'
  EXPECT_EQ(body[3].value->args[1]->number, 31);  // 'H1F'
  EXPECT_TRUE(body[9].after_continue);            // the statement after CONTINUE
  EXPECT_EQ(body[8].value->args[1]->kind, Expr::Kind::kOmitted);
  EXPECT_TRUE(r.module.routines[1].params[0].open_array);
  const std::string dat =
      "DEFDAT prog PUBLIC\nENUM MODE SLOW, FAST\nSTRUC PAIR INT n, BOOL on\n"
      "SIGNAL LAMP $OUT[5]\nENDDAT\n";
  const ParseResult d = Parse(dat, "prog.dat");
  ASSERT_TRUE(d.Ok()) << Joined(d.errors);
  ASSERT_EQ(d.module.types.size(), 2u);
  EXPECT_EQ(d.module.types[1].members[1], (std::pair<std::string, std::string>{"BOOL", "ON"}));
  // HELPER is declared EXT and defined in another module given: it resolves.
  const ParseResult helper =
      Parse("DEF helper(a[] :OUT, k :IN)\nDECL REAL a[]\nDECL INT k\nEND\n", "helper.src");
  ASSERT_TRUE(helper.Ok()) << Joined(helper.errors);
  EXPECT_EQ(Resolve({r.module, d.module, helper.module}), std::vector<std::string>{});
  // Without it, the EXT names a routine no file defines.
  EXPECT_EQ(Resolve({r.module, d.module}),
            std::vector<std::string>{"prog.src:8: unknown routine HELPER: declared EXT but "
                                     "defined in none of the files given, and not a built-in of "
                                     "the virtual controller"});
}

TEST(KrlParser, DataListsAsAKrcWritesThemParseAndResolve) {
  // The forms a KRC's own .dat files use: array elements initialised line by line (also of a
  // multi-dimensional array), GLOBAL without DECL, EXTP/EXTFCTP with named parameters, and
  // open arrays of two dimensions passed whole.
  const std::string dat =
      "DEFDAT cell PUBLIC\n"
      "DECL FRAME pre[3]\npre[1]={X -150.0,Y 0.0,Z 150.0,A 0.0,B 0.0,C 0.0}\n"
      "pre[3]={X 1.5}\nREAL grid[2,2]\ngrid[2,1]=4.5\n"
      "GLOBAL INT delay_ms=84\nGLOBAL CONST INT LANES=3\n"
      "EXTP RESET_BUFFER ( )\nEXTFCTP INT ENERGY(CHAR name[256] :IN, REAL m[,] :OUT)\n"
      "ENDDAT\n";
  const ParseResult d = Parse(dat, "cell.dat");
  ASSERT_TRUE(d.Ok()) << Joined(d.errors);
  ASSERT_EQ(d.module.data_inits.size(), 3u);
  EXPECT_EQ(d.module.data_inits[2].target->args.size(), 3u);  // grid, 2, 1
  ASSERT_EQ(d.module.externs.size(), 2u);
  EXPECT_TRUE(d.module.externs[1].function);
  EXPECT_EQ(d.module.externs[1].params, 2);
  const std::string src =
      "DEF cell( )\nDECL REAL t[2,2]\nDECL RSIERR ret\nDECL INT h\n"
      "ret = ST_ANAIN(h, 0, 1, RSIUNIT_No)\nFILL(t[,])\ndelay_ms = LANES\nEND\n"
      "DEF FILL(m[,] :OUT)\nREAL m[,]\nm[1,2] = pre[1].X + grid[2,1]\nEND\n";
  const ParseResult s = Parse(src, "cell.src");
  ASSERT_TRUE(s.Ok()) << Joined(s.errors);
  EXPECT_EQ(s.module.routines[1].decls[0].dims, (std::vector<int>{0, 0}));
  EXPECT_EQ(Resolve({s.module, d.module}), std::vector<std::string>{});
  // An element line names what it initialises: an undeclared array, a variable in the value, an
  // index count that does not match, a value of the wrong type.
  const ParseResult bad = Parse(
      "DEFDAT cell\nDECL INT n[2]\nDECL REAL r\nm[1]=2\nn[1]=r\nn[1,1]=2\nn[2]=TRUE\nENDDAT\n",
      "bad.dat");
  ASSERT_TRUE(bad.Ok()) << Joined(bad.errors);
  const std::vector<std::string> why = Resolve({bad.module});
  EXPECT_EQ(why.size(), 4u) << Joined(why);
  EXPECT_NE(Joined(why).find("bad.dat:4: unknown variable M"), std::string::npos) << Joined(why);
  EXPECT_NE(Joined(why).find("bad.dat:5: an aggregate or a .dat's initial value takes constants"),
            std::string::npos)
      << Joined(why);
  EXPECT_NE(Joined(why).find("bad.dat:6: an array of 1 dimensions takes 1 indices, not 2"),
            std::string::npos)
      << Joined(why);
  EXPECT_NE(Joined(why).find("bad.dat:7: the initial value"), std::string::npos) << Joined(why);
}

TEST(KrlParser, NestingDeeperThanTheLimitIsAnErrorNotACrash) {
  for (const std::string& open : {std::string("("), std::string("-"), std::string("NOT ")}) {
    std::string text = "DEF a( )\n  x = ";
    for (int i = 0; i < 3000; ++i) text += open;
    text += "1";
    if (open == "(") text += std::string(3000, ')');
    text += "\nEND\n";
    const ParseResult r = Parse(text, "deep.src");
    ASSERT_FALSE(r.Ok());
    EXPECT_EQ(r.errors.front(), "deep.src:2: nested deeper than 64") << open;
  }
  std::string ifs = "DEF a( )\n";
  for (int i = 0; i < 2000; ++i) ifs += "IF TRUE THEN\n";
  for (int i = 0; i < 2000; ++i) ifs += "ENDIF\n";
  ifs += "END\n";
  const ParseResult r = Parse(ifs, "ifs.src");
  ASSERT_FALSE(r.Ok());
  EXPECT_EQ(r.errors.front(), "ifs.src:65: nested deeper than 64");
  // Within the limit it parses.
  std::string ok = "DEF a( )\n  x = ";
  for (int i = 0; i < 40; ++i) ok += "(";
  ok += "1" + std::string(40, ')') + "\nEND\n";
  EXPECT_TRUE(Parse(ok, "ok.src").Ok());
}

TEST(KrlResolve, WhatAKrcCompilerRefusesIsNamedWithFileAndLine) {
  const std::string file = kExamples + "/unresolved.src";
  const ParseResult r = ParseFile(file);
  ASSERT_TRUE(r.Ok()) << Joined(r.errors);
  const std::vector<std::string> expected = {
      file +
          ":9: unknown routine RSI_CREATE (not defined in the files given, not declared EXT "
          "there, and not a built-in of the virtual controller)",
      file +
          ":10: unknown routine MISSING_ROUTINE (not defined in the files given, not declared "
          "EXT there, and not a built-in of the virtual controller)",
      file + ":11: the assignment: RSIERR cannot be assigned to INT",
      file +
          ":15: an aggregate or a .dat's initial value takes constants only, not an expression "
          "with Z: assign the member in a statement instead",
  };
  std::vector<std::string> got = Resolve({r.module});
  EXPECT_EQ(got, expected) << Joined(got);
  // Types: an unknown one, an enum value of another enum, a condition that is not a BOOL.
  const ParseResult t = Parse(
      "DEF a( )\n  DECL STRING s\n  DECL RSIERR e\n  DECL INT i\n  e = #INITMOV\n"
      "  IF i THEN\n    HALT\n  ENDIF\n  i = SQRT(e)\nEND\n",
      "t.src");
  ASSERT_TRUE(t.Ok()) << Joined(t.errors);
  const std::vector<std::string> types = {
      "t.src:2: unknown type STRING of S (INT REAL BOOL CHAR AXIS E6AXIS FRAME POS E6POS, or an "
      "ENUM or STRUC declared in the files given)",
      "t.src:5: the assignment: #INITMOV is not a value of RSIERR",
      "t.src:6: IF's condition must be a BOOL, not INT",
      "t.src:9: argument 1 of SQRT: RSIERR cannot be assigned to REAL"};
  got = Resolve({t.module});
  EXPECT_EQ(got, types) << Joined(got);
}

TEST(KrlResolve, TheProgramOfKrlAndTheExamplesResolve) {
  const ParseResult src = ParseFile(kKrl + "/OrientedPickingWithScan.src");
  const ParseResult dat = ParseFile(kKrl + "/OrientedPickingWithScan.dat");
  ASSERT_TRUE(src.Ok() && dat.Ok());
  EXPECT_EQ(Resolve({src.module, dat.module}), std::vector<std::string>{});
  for (const char* name : {"rsi_ethernet_example.src", "pick_and_place.src"}) {
    const ParseResult r = ParseFile(kExamples + "/" + name);
    ASSERT_TRUE(r.Ok()) << name;
    const std::vector<std::string> got = Resolve({r.module});
    EXPECT_EQ(got, std::vector<std::string>{}) << name << ":\n" << Joined(got);
  }
}

// What is not a KRL module at all - nothing, a folder, a binary, a file that is not there - is
// one problem that says what it is (the fuzzer's first find: an empty text escaped as an
// exception of the parser's own).
TEST(KrlParser, WhatIsNotAModuleIsOneProblemThatSaysWhatItIs) {
  const ParseResult empty = Parse("", "empty.src");
  ASSERT_EQ(empty.errors.size(), 1u);
  EXPECT_EQ(empty.errors[0], "empty.src:1: no DEF in the file");
  EXPECT_EQ(Parse("   \n; only a comment\n", "c.src").errors.size(), 1u);
  std::string binary(3000, '\0');
  for (std::size_t i = 0; i < binary.size(); ++i) binary[i] = static_cast<char>(i * 7);
  const ParseResult bin = Parse(binary, "bin.src");
  ASSERT_EQ(bin.errors.size(), 1u);
  EXPECT_EQ(bin.errors[0], "bin.src: not a KRL source text (binary content)");
  // Garbage that is text: at most 50 problems listed, the rest counted.
  const ParseResult noise = Parse(std::string(2000, '?') + "\n", "noise.src");
  EXPECT_LE(noise.errors.size(), 53u);
  EXPECT_NE(noise.errors.back().find("more problems"), std::string::npos) << noise.errors.back();
  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  const ParseResult folder = ParseFile(dir.string());
  ASSERT_EQ(folder.errors.size(), 1u);
  EXPECT_NE(folder.errors[0].find("is a directory, not a regular file"), std::string::npos)
      << folder.errors[0];
  const ParseResult missing = ParseFile("/nonexistent/x.src");
  ASSERT_EQ(missing.errors.size(), 1u);
  EXPECT_NE(missing.errors[0].find("no such file"), std::string::npos) << missing.errors[0];
}

// Numbers past a double's or KRL's INT range are problems with their line (the fuzzer's second
// find: 1E999 escaped as std::out_of_range from the lexer).
TEST(KrlParser, ANumberOutOfRangeIsAProblemWithItsLine) {
  const ParseResult real = Parse("DEF t()\nDECL REAL X\nX = 5E1155555\nEND\n", "r.src");
  ASSERT_FALSE(real.errors.empty());
  EXPECT_EQ(real.errors[0], "r.src:3: the number 5E1155555 is out of range");
  const ParseResult integer = Parse("DEF t()\nDECL INT N\nN = 3000000000\nEND\n", "i.src");
  ASSERT_FALSE(integer.errors.empty());
  EXPECT_EQ(integer.errors[0],
            "i.src:3: the integer 3000000000 is outside KRL's INT range (-2147483648 to "
            "2147483647)");
  EXPECT_TRUE(Parse("DEF t()\nDECL INT N\nN = 2147483647\nEND\n", "ok.src").Ok());
}

}  // namespace
}  // namespace binpick::krl
