// ivm bench: studies that measure rather than convert. `ivm bench accuracy` runs the accuracy study
// (accuracy/study_runner.h): every intersection variant on the same rays at R/s = 1 .. 1e7 against an
// exact rational reference, and their speed; it writes the JSON document and the report made from it.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "diagnostics.h"
#include "exit_codes.h"
#include "study_runner.h"
#include "writer.h"

namespace ivm {
namespace {

struct AccuracyOptions {
    std::string json_path, markdown_path, plots_dir;
    bool quick = false, no_timing = false, force = false;
};

std::string commandLine(const AccuracyOptions& o) {
    std::string s = "ivm bench accuracy";
    if (o.quick) s += " --quick";
    if (o.no_timing) s += " --no-timing";
    if (!o.json_path.empty()) s += " --json " + o.json_path;
    if (!o.markdown_path.empty()) s += " --markdown " + o.markdown_path;
    if (!o.plots_dir.empty()) s += " --plots " + o.plots_dir;
    return s;
}

int runAccuracy(const AccuracyOptions& o) {
    accuracy::StudyOptions so;
    if (o.quick) {
        so.generic = 600;
        so.grazing = 300;
        so.parallel = 100;
        so.terrain_cells = 12;
        so.sphere_subdivisions = 2;
        so.far_subdivisions = 4;
        so.timing_pairs = 1 << 13;
        so.repeats = 3;
        so.self_primaries = 100;
        so.self_rays_per_hit = 16;
    }
    so.timing = !o.no_timing;
    nlohmann::json doc = accuracy::runAccuracyStudy(so, [](const std::string& what) {
        std::fprintf(stderr, "ivm bench accuracy: %s\n", what.c_str());
    });
    doc["generator"] = generatorName();
    doc["command"] = commandLine(o);

    struct Output {
        std::string path, text;
    };
    std::vector<Output> outputs;
    if (!o.json_path.empty()) outputs.push_back({o.json_path, doc.dump(1) + "\n"});
    if (!o.markdown_path.empty()) outputs.push_back({o.markdown_path, accuracy::accuracyMarkdown(doc)});
    if (!o.plots_dir.empty()) {
        outputs.push_back({o.plots_dir + "/accuracy_frontier.svg", accuracy::frontierSvg(doc)});
        outputs.push_back({o.plots_dir + "/accuracy_scale.svg", accuracy::scaleSvg(doc)});
    }
    if (outputs.empty()) std::fputs(accuracy::accuracyMarkdown(doc).c_str(), stdout);
    for (const Output& out : outputs) {
        std::string error;
        const std::vector<uint8_t> bytes(out.text.begin(), out.text.end());
        if (writeFileAtomic(out.path, bytes, o.force, &error) != WriteStatus::kOk) {
            reportError(out.path, "cannot write", error);
            return kExitCannotWrite;
        }
    }
    return kExitOk;
}

}  // namespace

CLI::App* addBenchCommand(CLI::App& app, int* exit_code) {
    CLI::App* bench = app.add_subcommand("bench", "Measure: the accuracy study of the intersection variants.");
    bench->require_subcommand(1);
    auto* o = new AccuracyOptions();  // lives as long as the app (one per process)
    CLI::App* acc = bench->add_subcommand(
        "accuracy",
        "Every intersection variant (IVM forms, Moller-Trumbore, Woop-Benthin-Wald, Baldwin-Weber, Embree) on the\n"
        "same rays at R/s = 1 .. 1e7, against an exact rational reference: errors, misses, cracks, speed.\n"
        "Without outputs, prints the report (Markdown) on stdout.\n"
        "Example: ivm bench accuracy --json docs/accuracy.json --markdown docs/ACCURACY.md --plots docs --force");
    acc->add_option("--json", o->json_path, "write the study as JSON to FILE");
    acc->add_option("--markdown", o->markdown_path, "write the report (Markdown) to FILE");
    acc->add_option("--plots", o->plots_dir, "write accuracy_frontier.svg and accuracy_scale.svg into DIR");
    acc->add_flag("--quick", o->quick, "small ray sets (seconds, for a smoke test; default: the full study)");
    acc->add_flag("--no-timing", o->no_timing, "skip the speed measurements");
    acc->add_flag("--force", o->force, "overwrite existing outputs");
    acc->callback([o, exit_code]() { *exit_code = runAccuracy(*o); });
    return bench;
}

}  // namespace ivm
