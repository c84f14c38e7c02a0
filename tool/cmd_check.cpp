// ivm check: validate files. Structure and data, every rule of format/SPEC.md; a report in the style
// of the glTF-Validator with --json.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "deep_check.h"
#include "diagnostics.h"
#include "exit_codes.h"
#include "open_ivm.h"

namespace ivm {
namespace {

struct FileReport {
    std::string path;
    std::vector<Finding> findings;
    bool valid() const {
        for (const Finding& f : findings)
            if (f.severity == "error") return false;
        return true;
    }
};

FileReport checkFile(const std::string& path, bool deep, size_t max_findings) {
    FileReport report{path, {}};
    OpenedIvm opened;
    Finding finding;
    std::string io_error;
    if (!openIvm(path, IVM_CHECK_ALL, &opened, &finding, &io_error)) {
        if (!io_error.empty()) {
            finding = Finding{"IVM_IO_ERROR", "error", io_error, "/", 0};
        }
        report.findings.push_back(finding);
        return report;
    }
    if (deep) report.findings = deepCheck(opened.file, max_findings);
    return report;
}

nlohmann::json toJson(const std::vector<FileReport>& reports) {
    using nlohmann::json;
    json files = json::array();
    int invalid = 0;
    for (const FileReport& r : reports) {
        json messages = json::array();
        int counts[4] = {0, 0, 0, 0};
        for (const Finding& f : r.findings) {
            const int k = f.severity == "error" ? 0 : f.severity == "warning" ? 1 : f.severity == "info" ? 2 : 3;
            ++counts[k];
            messages.push_back(
                {{"code", f.code}, {"severity", f.severity}, {"message", f.message}, {"location", f.location}, {"rule", f.rule}});
        }
        invalid += !r.valid();
        files.push_back({{"path", r.path},
                         {"valid", r.valid()},
                         {"issues",
                          {{"numErrors", counts[0]},
                           {"numWarnings", counts[1]},
                           {"numInfos", counts[2]},
                           {"numHints", counts[3]},
                           {"messages", messages}}}});
    }
    return {{"generator", generatorName()},
            {"schema_version", 1},
            {"files", files},
            {"summary", {{"files", reports.size()}, {"valid", reports.size() - invalid}, {"invalid", invalid}}}};
}

}  // namespace

CLI::App* addCheckCommand(CLI::App& app, int* exit_code) {
    CLI::App* cmd = app.add_subcommand("check", "Validate .ivm files: structure, checksums and data, rule by rule.");
    cmd->footer(
        "Example: ivm check out/*.ivm --json\n"
        "Exit code 0 when every file is valid, 1 when any is not, 2 for a usage error.\n"
        "Each problem is printed as 'ivm: error: PATH: what (CODE, rule N, at LOCATION)'; rules are in format/SPEC.md.");
    auto paths = std::make_shared<std::vector<std::string>>();
    auto json_out = std::make_shared<bool>(false);
    auto quick = std::make_shared<bool>(false);
    cmd->add_option("files", *paths, "The .ivm files")->required();
    cmd->add_flag("--quick", *quick,
                  "Only the loader's rules (structure, checksums, ranges); skip the exact plane test, the\n"
                  "inverse-accuracy test and the flag test (default: all checks)");
    cmd->add_flag("--json", *json_out, "Print one JSON report on stdout (default: off)");
    auto max_findings = std::make_shared<size_t>(kDefaultFindingsPerCode);
    cmd->add_option("--max-findings", *max_findings,
                    "Deep-check findings listed per code and file; the rest are counted in one info\n"
                    "finding. 0 lists all (default: " + std::to_string(kDefaultFindingsPerCode) + ")");
    cmd->callback([=]() {
        std::vector<FileReport> reports;
        for (const std::string& p : *paths) {
            reports.push_back(checkFile(p, !*quick, *max_findings));
            for (const Finding& f : reports.back().findings)
                report(f.severity == "error" ? Severity::kError : Severity::kWarning, p, formatFinding(f));
        }
        bool all_valid = true;
        for (const FileReport& r : reports) all_valid = all_valid && r.valid();
        if (*json_out) {
            std::printf("%s\n", toJson(reports).dump(2).c_str());
        } else {
            for (const FileReport& r : reports)
                if (r.valid()) std::printf("%s: valid\n", r.path.c_str());
        }
        *exit_code = all_valid ? kExitOk : kExitFailed;
    });
    return cmd;
}

}  // namespace ivm
