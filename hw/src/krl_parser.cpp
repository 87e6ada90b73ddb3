#include <algorithm>
#include <cctype>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/krl/krl.hpp>

#include "krl_lexer.hpp"

namespace binpick::krl {

namespace {

using namespace internal;

// ---- The parser ---------------------------------------------------------------------------------

const std::set<std::string> kTypes = {"INT",    "REAL",  "BOOL", "CHAR", "AXIS",
                                      "E6AXIS", "FRAME", "POS",  "E6POS"};

// KRL that is not in the subset: named, so that the message says what it is.
const std::set<std::string> kUnsupported = {"CIRC",       "CIRC_REL", "SPLINE", "ENDSPLINE",
                                            "SPL",        "SLIN",     "SCIRC",  "SPTP",
                                            "PTP_SPLINE", "TRIGGER",  "GOTO",   "ANIN",
                                            "ANOUT",      "PULSE",    "CWRITE", "CREAD",
                                            "COPEN",      "CCLOSE",   "IMPORT", "ON_ERROR_PROCEED",
                                            "DIGIN",      "SREAD",    "SWRITE"};

// Counts nesting while it lives; past kMaxNesting the parse stops with a message (deep input
// must not overflow the stack).
class Nesting {
 public:
  explicit Nesting(int& depth) : depth_(depth) { ++depth_; }
  ~Nesting() { --depth_; }
  Nesting(const Nesting&) = delete;
  Nesting& operator=(const Nesting&) = delete;

 private:
  int& depth_;
};

class ParseError : public std::exception {};

class Parser {
 public:
  Parser(std::vector<Token> tokens, std::string file, std::vector<std::string>& errors)
      : t_(std::move(tokens)), file_(std::move(file)), errors_(errors) {}

  Module Run() {
    Module m;
    m.file = file_;
    module_ = &m;
    SkipEmptyLines();
    if (Is("DEFDAT")) {
      ParseData(m);
    } else {
      while (!At(Token::Kind::kEnd)) {
        SkipEmptyLines();
        if (At(Token::Kind::kEnd)) break;
        try {
          if (deep_) {  // the rest of the file is not read: one message is enough
            while (!At(Token::Kind::kEnd)) Advance();
            break;
          }
          Routine r = ParseRoutine();
          if (m.name.empty()) m.name = r.name;
          m.routines.push_back(std::move(r));
        } catch (const ParseError&) {
          // Resynchronise at the next DEF.
          while (!At(Token::Kind::kEnd) && !(Is("DEF") || Is("DEFFCT") || Is("GLOBAL"))) Advance();
        }
      }
      if (m.routines.empty() && errors_.empty()) Fail("no DEF in the file");
    }
    m.statements = statements_;
    return m;
  }

 private:
  // -- tokens
  const Token& Peek(std::size_t ahead = 0) const {
    return t_[std::min(pos_ + ahead, t_.size() - 1)];
  }
  bool At(Token::Kind k) const { return Peek().kind == k; }
  bool Is(const char* word, std::size_t ahead = 0) const {
    return Peek(ahead).kind == Token::Kind::kName && Peek(ahead).text == word;
  }
  bool IsSymbol(const char* s) const {
    return Peek().kind == Token::Kind::kSymbol && Peek().text == s;
  }
  Token Advance() { return t_[pos_ < t_.size() - 1 ? pos_++ : pos_]; }
  int Line() const { return Peek().line; }
  [[noreturn]] void Fail(const std::string& what) {
    errors_.push_back(file_ + ":" + std::to_string(Line()) + ": " + what);
    throw ParseError{};
  }
  // Entered a nested construct: past the limit, one message and the parse of the file ends.
  void Deeper() {
    if (depth_ <= kMaxNesting) return;
    if (!deep_) {
      deep_ = true;
      Fail("nested deeper than " + std::to_string(kMaxNesting));
    }
    throw ParseError{};
  }
  std::string Describe(const Token& t) const {
    switch (t.kind) {
      case Token::Kind::kEndOfLine:
        return "the end of the line";
      case Token::Kind::kEnd:
        return "the end of the file";
      case Token::Kind::kString:
        return "\"" + t.text + "\"";
      default:
        return "'" + t.text + "'";
    }
  }
  void Expect(const char* symbol) {
    if (!IsSymbol(symbol))
      Fail(std::string("expected '") + symbol + "', found " + Describe(Peek()));
    Advance();
  }
  void ExpectWord(const char* word) {
    if (!Is(word)) Fail(std::string("expected ") + word + ", found " + Describe(Peek()));
    Advance();
  }
  std::string Name(const char* what) {
    if (!At(Token::Kind::kName))
      Fail(std::string("expected ") + what + ", found " + Describe(Peek()));
    return Advance().text;
  }
  void EndOfLine() {
    if (!At(Token::Kind::kEndOfLine) && !At(Token::Kind::kEnd))
      Fail("unexpected " + Describe(Peek()) + " at the end of the statement");
    while (At(Token::Kind::kEndOfLine)) Advance();
  }
  void SkipEmptyLines() {
    while (At(Token::Kind::kEndOfLine)) Advance();
  }
  void SkipLine() {
    while (!At(Token::Kind::kEndOfLine) && !At(Token::Kind::kEnd)) Advance();
    SkipEmptyLines();
  }

  // -- files
  void ParseData(Module& m) {
    Advance();  // DEFDAT
    m.is_data = true;
    m.name = Name("the DEFDAT's name");
    if (Is("PUBLIC")) Advance();
    EndOfLine();
    for (;;) {
      SkipEmptyLines();
      if (At(Token::Kind::kEnd)) {
        errors_.push_back(file_ + ":" + std::to_string(Line()) + ": DEFDAT " + m.name +
                          " has no ENDDAT");
        return;
      }
      if (Is("ENDDAT")) {
        Advance();
        return;
      }
      try {
        if (At(Token::Kind::kName) && Peek(1).kind == Token::Kind::kSymbol &&
            (Peek(1).text == "[" || Peek(1).text == ".")) {
          // An element's (or a member's) initial value: NAME[1]=..., as the KRC writes arrays
          // into a .dat.
          Stmt s;
          s.line = Line();
          s.kind = Stmt::Kind::kAssign;
          s.target = ParseExpr();
          if (s.target->kind != Expr::Kind::kIndex && s.target->kind != Expr::Kind::kMember)
            Fail("expected an element of an array declared before, found " + Describe(Peek()));
          Expect("=");
          s.value = ParseExpr();
          m.data_inits.push_back(std::move(s));
        } else if (!ParseDeclaration(m, nullptr)) {
          Fail("expected a declaration, found " + Describe(Peek()));
        }
        EndOfLine();
      } catch (const ParseError&) {
        if (deep_) {
          while (!At(Token::Kind::kEnd)) Advance();
          return;
        }
        SkipLine();
      }
    }
  }

  Routine ParseRoutine() {
    Routine r;
    r.line = Line();
    if (Is("GLOBAL")) {
      Advance();
      r.global = true;
    }
    if (Is("DEFFCT")) {
      Advance();
      r.function = true;
      r.return_type = Name("the function's type");
    } else if (Is("DEF")) {
      Advance();
    } else {
      Fail("expected DEF or DEFFCT, found " + Describe(Peek()));
    }
    r.name = Name("the routine's name");
    Expect("(");
    while (!IsSymbol(")")) {
      Param p;
      p.name = Name("a parameter");
      if (IsSymbol("[")) {  // an open array: name[] or name[,]
        Advance();
        while (IsSymbol(",")) Advance();
        Expect("]");
        p.open_array = true;
      }
      if (IsSymbol(":")) {
        Advance();
        const std::string dir = Name("IN or OUT");
        if (dir != "IN" && dir != "OUT") Fail("a parameter is :IN or :OUT, not :" + dir);
        p.out = dir == "OUT";
      }
      r.params.push_back(p);
      if (IsSymbol(","))
        Advance();
      else if (!IsSymbol(")"))
        Fail("expected ',' or ')' in the parameters, found " + Describe(Peek()));
    }
    Advance();
    EndOfLine();
    const char* end = r.function ? "ENDFCT" : "END";
    r.body = ParseBlock({end}, &r);
    ExpectWord(end);
    EndOfLine();
    return r;
  }

  // DECL [GLOBAL] [CONST] TYPE name[dims] [= value] {, name[dims] [= value]}
  std::vector<Decl> ParseDecls() {
    std::vector<Decl> out;
    const int line = Line();
    bool global = false;
    if (Is("GLOBAL")) {  // GLOBAL DECL ... or DECL GLOBAL ...
      Advance();
      global = true;
    }
    if (Is("DECL")) Advance();
    if (Is("GLOBAL")) {
      Advance();
      global = true;
    }
    bool is_const = false;
    if (Is("CONST")) {
      Advance();
      is_const = true;
    }
    const std::string type = Name("a type");
    for (;;) {
      Decl d;
      d.line = line;
      d.type = type;
      d.is_const = is_const;
      d.global = global;
      d.name = Name("the declared name");
      if (IsSymbol("[")) {
        Advance();
        if (IsSymbol("]") || IsSymbol(",")) {  // an open array: a parameter's, name[] or name[,]
          d.dims.push_back(0);
          while (IsSymbol(",")) {
            Advance();
            d.dims.push_back(0);
          }
          Expect("]");
        } else {
          for (;;) {
            if (At(Token::Kind::kName) && constants_.count(Peek().text)) {  // a CONST INT size
              d.dims.push_back(constants_[Advance().text]);
            } else {
              if (!At(Token::Kind::kNumber) || !Peek().integer)
                Fail("an array size must be a whole number or a CONST INT declared before");
              d.dims.push_back(static_cast<int>(Advance().number));
            }
            if (!IsSymbol(",")) break;
            Advance();
          }
          Expect("]");
        }
      }
      if (IsSymbol("=")) {
        Advance();
        d.init = ParseExpr();
        if (is_const && type == "INT" && d.init->kind == Expr::Kind::kNumber && d.init->integer)
          constants_[d.name] = static_cast<int>(d.init->number);
      }
      out.push_back(std::move(d));
      if (!IsSymbol(",")) return out;
      Advance();
    }
  }

  bool IsDeclStart() const {
    if (Is("DECL") || Is("CONST") || Is("ENUM") || Is("STRUC") || Is("EXT") || Is("EXTFCT") ||
        Is("EXTP") || Is("EXTFCTP"))
      return true;
    if (Is("SIGNAL")) return true;
    if (Is("GLOBAL") &&
        (Is("ENUM", 1) || Is("STRUC", 1) || Is("DECL", 1) || Is("SIGNAL", 1) || Is("CONST", 1)))
      return true;
    if (Is("GLOBAL") && Peek(1).kind == Token::Kind::kName &&
        (kTypes.count(Peek(1).text) || declared_types_.count(Peek(1).text)) &&
        Peek(2).kind == Token::Kind::kName)
      return true;  // GLOBAL INT name: DECL is optional
    return Peek().kind == Token::Kind::kName &&
           (kTypes.count(Peek().text) || declared_types_.count(Peek().text)) &&
           Peek(1).kind == Token::Kind::kName;
  }

  // One declaration line of any kind: DECL, ENUM, STRUC, EXT, EXTFCT. Data go to `routine`'s
  // declarations when given, else to the module's. False when the line is none of them.
  bool ParseDeclaration(Module& m, Routine* routine) {
    const int line = Line();
    const bool global = Is("GLOBAL") && (Is("ENUM", 1) || Is("STRUC", 1) || Is("SIGNAL", 1));
    if (global) Advance();
    if (Is("SIGNAL")) {
      Advance();
      Signal sig;
      sig.line = line;
      sig.global = global;
      sig.name = Name("the SIGNAL's name");
      const auto io = [&](int* index) {
        const std::string n = Name("$IN or $OUT");
        if (n != "$IN" && n != "$OUT") Fail("a SIGNAL is of $IN or $OUT, not " + n);
        Expect("[");
        if (!At(Token::Kind::kNumber) || !Peek().integer) Fail("a SIGNAL's index is a number");
        *index = static_cast<int>(Advance().number);
        Expect("]");
        return n;
      };
      sig.io = io(&sig.first);
      sig.last = sig.first;
      if (Is("TO")) {
        Advance();
        if (io(&sig.last) != sig.io) Fail("a SIGNAL group stays in one of $IN or $OUT");
        if (sig.last < sig.first || sig.last - sig.first >= 32)
          Fail("a SIGNAL group is 1 to 32 bits, first to last");
      }
      m.signals.push_back(std::move(sig));
      return true;
    }
    if (Is("ENUM")) {
      Advance();
      TypeDecl t;
      t.line = line;
      t.global = global;
      t.is_enum = true;
      t.name = Name("the ENUM's name");
      for (;;) {
        t.values.push_back(Name("an enumeration value"));
        if (!IsSymbol(",")) break;
        Advance();
      }
      declared_types_.insert(t.name);
      m.types.push_back(std::move(t));
      return true;
    }
    if (Is("STRUC")) {
      Advance();
      TypeDecl t;
      t.line = line;
      t.global = global;
      t.name = Name("the STRUC's name");
      std::string type = Name("a member's type");
      for (;;) {
        const std::string member = Name("a member's name");
        if (IsSymbol("[")) Fail("an array member of a STRUC is not in the subset");
        t.members.emplace_back(type, member);
        if (!IsSymbol(",")) break;
        Advance();
        // "TYPE name" starts a new group; a lone name continues the last type's group.
        if (At(Token::Kind::kName) && Peek(1).kind == Token::Kind::kName) type = Advance().text;
      }
      declared_types_.insert(t.name);
      m.types.push_back(std::move(t));
      return true;
    }
    if (Is("EXT") || Is("EXTFCT") || Is("EXTP") || Is("EXTFCTP")) {
      // EXTP and EXTFCTP: the KRC's own files declare with them routines that take parameters
      // from another interpreter; to a caller they are EXT and EXTFCT.
      Extern e;
      e.line = line;
      const std::string word = Advance().text;
      e.function = word == "EXTFCT" || word == "EXTFCTP";
      if (e.function) e.return_type = Name("the function's type");
      e.name = Name("the routine's name");
      Expect("(");
      while (!IsSymbol(")")) {
        Name("a parameter's type");
        if (At(Token::Kind::kName)) Advance();  // a parameter's name, as the KRC's own files give
        if (IsSymbol("[")) {                    // [], [,] or a size, [256]
          Advance();
          while (IsSymbol(",") || (At(Token::Kind::kNumber) && Peek().integer)) Advance();
          Expect("]");
        }
        if (IsSymbol(":")) {
          Advance();
          const std::string dir = Name("IN or OUT");
          if (dir != "IN" && dir != "OUT") Fail("a parameter is :IN or :OUT, not :" + dir);
        }
        ++e.params;
        if (IsSymbol(","))
          Advance();
        else if (!IsSymbol(")"))
          Fail("expected ',' or ')' in the parameters, found " + Describe(Peek()));
      }
      Advance();
      m.externs.push_back(std::move(e));
      return true;
    }
    if (!IsDeclStart()) return false;
    for (Decl& d : ParseDecls()) (routine ? routine->decls : m.data).push_back(std::move(d));
    return true;
  }

  // Statements up to one of the terminator words (left unconsumed).
  Block ParseBlock(std::initializer_list<const char*> terminators, Routine* routine) {
    Block block;
    const Nesting nesting(depth_);
    Deeper();
    bool after_continue = false;
    for (;;) {
      SkipEmptyLines();
      if (At(Token::Kind::kEnd)) {
        std::string names;
        for (const char* t : terminators) names += (names.empty() ? "" : " or ") + std::string(t);
        Fail("the file ends before " + names);
      }
      for (const char* t : terminators)
        if (Is(t)) return block;
      try {
        if (IsDeclStart()) {
          if (!routine) Fail("a declaration inside a control structure");
          if (!block.empty()) Fail("a declaration after the routine's first statement");
          ParseDeclaration(*module_, routine);
          EndOfLine();
          continue;
        }
        if (Is("CONTINUE")) {  // the next statement does not stop the advance run
          Advance();
          EndOfLine();
          after_continue = true;
          continue;
        }
        block.push_back(ParseStatement(routine));
        block.back().after_continue = after_continue;
        after_continue = false;
        ++statements_;
      } catch (const ParseError&) {
        if (deep_) throw;
        SkipLine();
      }
    }
  }

  Stmt ParseStatement(Routine* /*routine*/) {
    Stmt s;
    s.line = Line();
    const Token& t = Peek();
    if (t.kind == Token::Kind::kName && kUnsupported.count(t.text)) {
      Fail("'" + t.text + "' is not in the KRL subset the interpreter runs (PROTOCOL.md)");
    }
    if (Is("IF")) {
      Advance();
      s.kind = Stmt::Kind::kIf;
      s.value = ParseExpr();
      ExpectWord("THEN");
      EndOfLine();
      s.body = ParseBlock({"ELSE", "ENDIF"}, nullptr);
      if (Is("ELSE")) {
        Advance();
        EndOfLine();
        s.other = ParseBlock({"ENDIF"}, nullptr);
      }
      ExpectWord("ENDIF");
    } else if (Is("WHILE")) {
      Advance();
      s.kind = Stmt::Kind::kWhile;
      s.value = ParseExpr();
      EndOfLine();
      s.body = ParseBlock({"ENDWHILE"}, nullptr);
      Advance();
    } else if (Is("FOR")) {
      Advance();
      s.kind = Stmt::Kind::kFor;
      s.target = Primary();
      if (s.target->kind != Expr::Kind::kName) Fail("FOR needs a variable");
      Expect("=");
      s.value = ParseExpr();
      ExpectWord("TO");
      s.extra = ParseExpr();
      if (Is("STEP")) {
        Advance();
        s.step = ParseExpr();
      }
      EndOfLine();
      s.body = ParseBlock({"ENDFOR"}, nullptr);
      Advance();
    } else if (Is("REPEAT")) {
      Advance();
      s.kind = Stmt::Kind::kRepeat;
      EndOfLine();
      s.body = ParseBlock({"UNTIL"}, nullptr);
      Advance();
      s.value = ParseExpr();
    } else if (Is("LOOP")) {
      Advance();
      s.kind = Stmt::Kind::kLoop;
      EndOfLine();
      s.body = ParseBlock({"ENDLOOP"}, nullptr);
      Advance();
    } else if (Is("EXIT")) {
      Advance();
      s.kind = Stmt::Kind::kExit;
    } else if (Is("SWITCH")) {
      Advance();
      s.kind = Stmt::Kind::kSwitch;
      s.value = ParseExpr();
      EndOfLine();
      SkipEmptyLines();
      while (Is("CASE")) {
        Advance();
        Stmt::Case c;
        c.labels.push_back(ParseExpr());
        while (IsSymbol(",")) {
          Advance();
          c.labels.push_back(ParseExpr());
        }
        EndOfLine();
        c.body = ParseBlock({"CASE", "DEFAULT", "ENDSWITCH"}, nullptr);
        s.cases.push_back(std::move(c));
      }
      if (Is("DEFAULT")) {
        Advance();
        EndOfLine();
        s.other = ParseBlock({"ENDSWITCH"}, nullptr);
      }
      ExpectWord("ENDSWITCH");
    } else if (Is("WAIT")) {
      Advance();
      if (Is("FOR")) {
        Advance();
        s.kind = Stmt::Kind::kWaitFor;
      } else if (Is("SEC")) {
        Advance();
        s.kind = Stmt::Kind::kWaitSec;
      } else {
        Fail("expected WAIT FOR or WAIT SEC, found WAIT " + Describe(Peek()));
      }
      s.value = ParseExpr();
    } else if (Is("HALT")) {
      Advance();
      s.kind = Stmt::Kind::kHalt;
    } else if (Is("BRAKE")) {
      Advance();
      s.kind = Stmt::Kind::kBrake;
      if (Is("F")) Advance();
    } else if (Is("RESUME")) {
      Advance();
      s.kind = Stmt::Kind::kResume;
    } else if (Is("RETURN")) {
      Advance();
      s.kind = Stmt::Kind::kReturn;
      if (!At(Token::Kind::kEndOfLine)) s.value = ParseExpr();
    } else if (Is("PTP") || Is("LIN") || Is("PTP_REL") || Is("LIN_REL")) {
      s.kind = Stmt::Kind::kMotion;
      s.word = Advance().text;
      s.target = ParseExpr();
      while (At(Token::Kind::kName) || At(Token::Kind::kEnum)) {
        const std::string w = Advance().text;
        if (w == "C_PTP" || w == "C_DIS" || w == "C_VEL" || w == "C_ORI") {
          if (!s.approximation.empty() && !(s.approximation == "C_PTP" && w != "C_PTP"))
            Fail("two approximations after " + s.word + ": " + s.approximation + " and " + w);
          // PTP C_PTP C_DIS: the PTP's own and the CP criterion for a LIN after it.
          if (s.approximation.empty() || w == "C_PTP") s.approximation = w;
        } else if ((w == "#BASE" || w == "#TOOL") && s.word.ends_with("_REL")) {
          s.frame = w;
        } else {
          Fail("'" + w + "' after " + s.word +
               " is not in the subset (C_PTP, C_DIS, and #BASE or "
               "#TOOL after a relative motion)");
        }
      }
    } else if (Is("INTERRUPT") || (Is("GLOBAL") && Is("INTERRUPT", 1))) {
      if (Is("GLOBAL")) Advance();
      Advance();
      if (Is("DECL")) {
        Advance();
        s.kind = Stmt::Kind::kInterruptDecl;
        s.target = ParseExpr();
        ExpectWord("WHEN");
        s.value = ParseExpr();
        ExpectWord("DO");
        s.extra = Postfix();
        if (s.extra->kind != Expr::Kind::kCall) Fail("INTERRUPT ... DO needs a routine call");
      } else if (Is("ON") || Is("OFF") || Is("ENABLE") || Is("DISABLE")) {
        s.kind = Stmt::Kind::kInterruptOnOff;
        s.word = Advance().text;
        if (!At(Token::Kind::kEndOfLine)) s.target = ParseExpr();
      } else {
        Fail("expected INTERRUPT DECL, ON, OFF, ENABLE or DISABLE, found INTERRUPT " +
             Describe(Peek()));
      }
    } else if (Is("END") || Is("ENDFCT") || Is("ENDIF") || Is("ENDWHILE") || Is("ENDFOR") ||
               Is("ENDLOOP") || Is("ENDSWITCH") || Is("ELSE") || Is("UNTIL") || Is("CASE") ||
               Is("DEFAULT") || Is("DEF") || Is("DEFFCT")) {
      Fail("'" + Peek().text + "' here does not close or continue anything open");
    } else {
      const ExprPtr e = ParseExpr();
      if (IsSymbol("=")) {
        if (e->kind != Expr::Kind::kName && e->kind != Expr::Kind::kIndex &&
            e->kind != Expr::Kind::kMember) {
          Fail("the left of '=' is not a variable");
        }
        Advance();
        s.kind = Stmt::Kind::kAssign;
        s.target = e;
        s.value = ParseExpr();
      } else if (e->kind == Expr::Kind::kCall) {
        s.kind = Stmt::Kind::kCall;
        s.value = e;
      } else {
        Fail("a statement must assign or call; " + Describe(Peek()) + " follows the expression");
      }
    }
    EndOfLine();
    return s;
  }

  // -- expressions, with KRL's priorities (lowest first): comparisons; OR B_OR; EXOR B_EXOR;
  // AND B_AND; + -; * /; the geometric ':'; NOT B_NOT and signs.
  ExprPtr ParseExpr() { return Comparison(); }

  ExprPtr MakeBinary(std::string op, ExprPtr a, ExprPtr b) {
    auto e = std::make_shared<Expr>();
    e->kind = Expr::Kind::kBinary;
    e->line = a->line;
    e->name = std::move(op);
    e->args = {std::move(a), std::move(b)};
    return e;
  }

  // One level of left-associative binary operators: words (OR, AND, ...) or symbols.
  ExprPtr Level(std::initializer_list<const char*> ops, ExprPtr (Parser::*next)()) {
    ExprPtr a = (this->*next)();
    for (;;) {
      const auto op = std::find_if(ops.begin(), ops.end(), [&](const char* o) {
        return std::isalpha(static_cast<unsigned char>(o[0])) ? Is(o) : IsSymbol(o);
      });
      if (op == ops.end()) return a;
      Advance();
      const Nesting nesting(depth_);  // a chain a+b+c+... nests its tree to the left
      Deeper();
      a = MakeBinary(*op, a, (this->*next)());
    }
  }
  ExprPtr Comparison() { return Level({"==", "<>", "<", "<=", ">", ">="}, &Parser::Or); }
  ExprPtr Or() { return Level({"OR", "B_OR"}, &Parser::Exor); }
  ExprPtr Exor() { return Level({"EXOR", "B_EXOR"}, &Parser::And); }
  ExprPtr And() { return Level({"AND", "B_AND"}, &Parser::Sum); }
  ExprPtr Sum() { return Level({"+", "-"}, &Parser::Product); }
  ExprPtr Product() { return Level({"*", "/"}, &Parser::Geometric); }
  ExprPtr Geometric() { return Level({":"}, &Parser::Unary); }
  ExprPtr Unary() {
    const Nesting nesting(depth_);
    Deeper();
    if (IsSymbol("-") || IsSymbol("+") || Is("NOT") || Is("B_NOT")) {
      auto e = std::make_shared<Expr>();
      e->kind = Expr::Kind::kUnary;
      e->line = Line();
      e->name = Advance().text;
      e->args = {Unary()};
      return e;
    }
    return Postfix();
  }
  ExprPtr Postfix() {
    ExprPtr e = Primary();
    for (;;) {
      if (IsSymbol("[")) {
        Advance();
        auto x = std::make_shared<Expr>();
        x->kind = Expr::Kind::kIndex;
        x->line = e->line;
        x->args.push_back(e);
        if (IsSymbol(",")) {  // name[,]: a whole array of two or more dimensions, as an argument
          while (IsSymbol(",")) Advance();
        } else if (!IsSymbol("]")) {
          x->args.push_back(ParseExpr());
          while (IsSymbol(",")) {
            Advance();
            x->args.push_back(ParseExpr());
          }
        }
        Expect("]");
        e = x;
      } else if (IsSymbol(".")) {
        Advance();
        auto x = std::make_shared<Expr>();
        x->kind = Expr::Kind::kMember;
        x->line = e->line;
        x->name = Name("a member name");
        x->args.push_back(e);
        e = x;
      } else if (IsSymbol("(") && e->kind == Expr::Kind::kName) {
        Advance();
        auto x = std::make_shared<Expr>();
        x->kind = Expr::Kind::kCall;
        x->line = e->line;
        x->name = e->name;
        if (!IsSymbol(")")) {
          for (;;) {
            if (IsSymbol(",") || IsSymbol(")")) {  // an optional argument left out
              auto omitted = std::make_shared<Expr>();
              omitted->kind = Expr::Kind::kOmitted;
              omitted->line = Line();
              x->args.push_back(omitted);
            } else {
              x->args.push_back(ParseExpr());
            }
            if (IsSymbol(")")) break;
            if (!IsSymbol(",")) Fail("expected ',' or ')' in a call, found " + Describe(Peek()));
            Advance();
          }
        }
        Advance();
        e = x;
      } else {
        return e;
      }
    }
  }
  ExprPtr Primary() {
    auto e = std::make_shared<Expr>();
    e->line = Line();
    const Token t = Peek();
    if (t.kind == Token::Kind::kNumber) {
      Advance();
      e->kind = Expr::Kind::kNumber;
      e->number = t.number;
      e->integer = t.integer;
    } else if (t.kind == Token::Kind::kString) {
      Advance();
      e->kind = Expr::Kind::kString;
      e->name = t.text;
    } else if (t.kind == Token::Kind::kEnum) {
      Advance();
      e->kind = Expr::Kind::kEnum;
      e->name = t.text;
    } else if (t.kind == Token::Kind::kName) {
      if (kUnsupported.count(t.text))
        Fail("'" + t.text + "' is not in the KRL subset the interpreter runs (PROTOCOL.md)");
      Advance();
      if (t.text == "TRUE" || t.text == "FALSE") {
        e->kind = Expr::Kind::kBool;
        e->number = t.text == "TRUE" ? 1 : 0;
      } else {
        e->kind = Expr::Kind::kName;
        e->name = t.text;
      }
    } else if (IsSymbol("(")) {
      Advance();
      ExprPtr inner = ParseExpr();
      Expect(")");
      return inner;
    } else if (IsSymbol("{")) {
      Advance();
      e->kind = Expr::Kind::kAggregate;
      if (At(Token::Kind::kName) && Peek(1).kind == Token::Kind::kSymbol && Peek(1).text == ":") {
        e->name = Advance().text;
        Advance();
      }
      while (!IsSymbol("}")) {
        std::string field = Name("a field name");
        if (IsSymbol("[")) {  // a CHAR array member given whole: NAME[] "text"
          Advance();
          Expect("]");
          field += "[]";
        }
        e->fields.push_back(std::move(field));
        e->args.push_back(ParseExpr());
        if (IsSymbol(","))
          Advance();
        else if (!IsSymbol("}"))
          Fail("expected ',' or '}' in an aggregate, found " + Describe(Peek()));
      }
      Advance();
    } else {
      Fail("expected a value, found " + Describe(t));
    }
    return e;
  }

  std::vector<Token> t_;
  std::size_t pos_ = 0;
  Module* module_ = nullptr;
  std::set<std::string> declared_types_;
  std::map<std::string, int> constants_;  // CONST INTs, for array sizes
  int depth_ = 0;
  bool deep_ = false;
  std::string file_;
  std::vector<std::string>& errors_;
  int statements_ = 0;
};

}  // namespace

ParseResult Parse(const std::string& text, const std::string& file) {
  ParseResult r;
  std::vector<Token> tokens = Lex(text, file, r.errors);
  Parser parser(std::move(tokens), file, r.errors);
  try {
    r.module = parser.Run();
  } catch (const ParseError&) {
    // Run reports every problem in r.errors before it gives up on the file.
  }
  return r;
}

ParseResult ParseFile(const std::string& path) {
  std::string text;
  try {
    // A KRC's module is a few hundred kB at the most.
    text = hw::ReadRegularFile(path, 16u << 20);
  } catch (const Error& e) {
    ParseResult r;
    r.errors.push_back(std::string(e.what()) + " (a KRL .src or .dat file is wanted)");
    return r;
  }
  return Parse(text, path);
}

}  // namespace binpick::krl
