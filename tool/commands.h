// The subcommands of `ivm`, one cmd_*.cpp each. Each adds itself to the app and, when it runs, stores
// its exit code (exit_codes.h) in *exit_code.
#pragma once

namespace CLI {
class App;
}

namespace ivm {

CLI::App* addConvertCommand(CLI::App& app, int* exit_code);
CLI::App* addInspectCommand(CLI::App& app, int* exit_code);
CLI::App* addCheckCommand(CLI::App& app, int* exit_code);
CLI::App* addRenderCommand(CLI::App& app, int* exit_code);
CLI::App* addTraceCommand(CLI::App& app, int* exit_code);
CLI::App* addBenchCommand(CLI::App& app, int* exit_code);

}  // namespace ivm
