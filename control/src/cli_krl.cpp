// binpick krl check FILE...: what the virtual controller's KRL interpreter cannot run, without
// running anything.
#include <ostream>

#include <binpick/control/cli.hpp>
#include <binpick/twin/krl.hpp>

#include "commands.hpp"

namespace binpick::control::internal {

void AddKrlCommands(CLI::App& app, CliContext& ctx) {
  CLI::App* krl = app.add_subcommand("krl", "The KRL program (krl/) and the twin's interpreter");
  krl->require_subcommand(1);
  auto files = std::make_shared<std::vector<std::string>>();
  CLI::App* check = krl->add_subcommand(
      "check",
      "Parse KRL files (.src, .dat) and list every construct outside the interpreter's "
      "subset, as FILE:LINE: what; nothing runs");
  check->add_option("FILE", *files, "KRL files")->required();
  check->callback(Guarded(ctx, [&ctx, files] {
    int problems = 0;
    for (const std::string& f : *files) {
      const twin::krl::ParseResult r = twin::krl::ParseFile(f);
      for (const std::string& e : r.errors) ctx.err << e << "\n";
      problems += static_cast<int>(r.errors.size());
      if (r.Ok()) {
        const twin::krl::Module& m = r.module;
        ctx.out << f << ": ok, "
                << (m.is_data ? std::to_string(m.data.size()) + " declarations"
                              : std::to_string(m.routines.size()) + " routines, " +
                                    std::to_string(m.statements) + " statements")
                << "\n";
      }
    }
    if (problems > 0) {
      ctx.err << problems << " problem" << (problems == 1 ? "" : "s") << "\n";
      return static_cast<int>(kExitFailure);
    }
    return static_cast<int>(kExitOk);
  }));
}

}  // namespace binpick::control::internal
