// ivm: convert meshes to .ivm files, inspect and check them, render and trace them.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "commands.h"
#include "exit_codes.h"
#include "ivm.h"
#include "memory_policy.h"
#include "writer.h"

int main(int argc, char** argv) {
    ivm::applyMemoryPolicy();  // first, before any thread (memory_policy.h)
    CLI::App app{"ivm: meshes to inverse-vertex-matrix (.ivm) files for ray tracing, and tools to use them."};
    app.require_subcommand(1);
    app.footer(std::string("Run 'ivm CMD --help' for a command's options.\n") + ivm::kExitCodesHelp);
    app.set_version_flag("--version",
                         std::string("ivm ") + IVM_TOOL_VERSION + " (writes .ivm format " +
                             std::to_string(IVM_FORMAT_VERSION_MAJOR) + "." +
                             std::to_string(IVM_FORMAT_VERSION_MINOR) + ")");
    ivm::removeTemporariesOnInterrupt();  // exit 130, no partial outputs
    int exit_code = ivm::kExitOk;
    ivm::addConvertCommand(app, &exit_code);
    ivm::addInspectCommand(app, &exit_code);
    ivm::addCheckCommand(app, &exit_code);
    ivm::addTraceCommand(app, &exit_code);
    ivm::addRenderCommand(app, &exit_code);
    ivm::addBenchCommand(app, &exit_code);

    // `ivm help CMD` is the same as `ivm CMD --help`.
    if (argc >= 2 && std::string(argv[1]) == "help") {
        if (argc == 2) {
            std::fputs(app.help().c_str(), stdout);
            return ivm::kExitOk;
        }
        for (CLI::App* sub : app.get_subcommands({})) {
            if (sub->get_name() == argv[2]) {
                std::fputs(sub->help().c_str(), stdout);
                return ivm::kExitOk;
            }
        }
        std::fprintf(stderr, "ivm: error: unknown command '%s'\n", argv[2]);
        return ivm::kExitUsage;
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        std::fprintf(stderr, "ivm: error: %s\n  hint: run 'ivm --help' or 'ivm CMD --help'\n", e.what());
        return ivm::kExitUsage;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "ivm: error: internal error (%s)\n", e.what());
        return ivm::kExitInternal;
    }
    return exit_code;
}
