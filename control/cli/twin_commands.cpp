// The commands of a build with the twin (CMake chooses this file or cell_commands.cpp).
#include "commands.hpp"

namespace binpick::control::internal {

void AddBuildCommands(CLI::App& app, CliContext& ctx) {
  AddSceneCommand(app, ctx);
  AddScanCommand(app, ctx);
  AddClearCommand(app, ctx);
  AddPerceptionCommands(app, ctx);
  AddCampaignCommands(app, ctx);
}

}  // namespace binpick::control::internal
