// ivm convert: meshes in, verified .ivm files out. Batches of files, directories and globs; parallel
// jobs; a summary at the end; never a partial output.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <glob.h>
#include <mutex>
#include <thread>
#include <unistd.h>

#include "commands.h"
#include "convert.h"
#include "diagnostics.h"
#include "exit_codes.h"
#include "writer.h"

namespace fs = std::filesystem;

namespace ivm {
namespace {

struct ConvertOptions {
    std::vector<std::string> inputs;
    std::string output;
    int jobs = 1;
    bool force = false;
    bool fail_fast = false;
    std::string report_path;
    std::string origin = "local";
    std::string record = "ivm12";
    uint32_t cluster_triangles = ConvertSettings{}.cluster_triangles;
    bool no_bvh = false;
    std::string bvh = "one-level";
};

struct Job {
    std::string input;
    std::string output;
};

struct JobResult {
    bool ok = false;
    int exit_code = kExitOk;
    std::string error;
    uint64_t input_bytes = 0, output_bytes = 0;
    ConvertStats stats;
    double seconds = 0;
};

bool isMeshExtension(const fs::path& p) {
    std::string e = p.extension().string();
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
    return e == ".obj" || e == ".ply" || e == ".off" || e == ".stl" || e == ".gltf" || e == ".glb" || e == ".drc";
}

bool hasGlobCharacters(const std::string& s) { return s.find_first_of("*?[") != std::string::npos; }

// Expands inputs into (input, relative path for mirroring) pairs, sorted and without duplicates so
// that the order of work and of the summary does not depend on the file system.
std::vector<std::pair<std::string, fs::path>> expandInputs(const std::vector<std::string>& inputs,
                                                           std::vector<std::string>* missing) {
    std::vector<std::pair<std::string, fs::path>> files;
    for (const std::string& in : inputs) {
        std::vector<std::string> matches;
        if (hasGlobCharacters(in) && !fs::exists(in)) {
            glob_t g{};
            if (::glob(in.c_str(), 0, nullptr, &g) == 0)
                for (size_t i = 0; i < g.gl_pathc; ++i) matches.push_back(g.gl_pathv[i]);
            ::globfree(&g);
            if (matches.empty()) missing->push_back(in);
        } else {
            matches.push_back(in);
        }
        for (const std::string& m : matches) {
            std::error_code ec;
            if (fs::is_directory(m, ec)) {
                std::vector<fs::path> found;
                for (auto it = fs::recursive_directory_iterator(m, fs::directory_options::skip_permission_denied, ec);
                     !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
                    if (it->is_regular_file(ec) && isMeshExtension(it->path())) found.push_back(it->path());
                std::sort(found.begin(), found.end());
                for (const fs::path& f : found) files.emplace_back(f.string(), fs::relative(f, m));
            } else {
                files.emplace_back(m, fs::path(m).filename());
            }
        }
    }
    std::sort(files.begin(), files.end());
    files.erase(std::unique(files.begin(), files.end()), files.end());
    return files;
}

JobResult runJob(const Job& job, const ConvertSettings& base, bool force) {
    JobResult r;
    const auto start = std::chrono::steady_clock::now();
    auto seconds_since = [](std::chrono::steady_clock::time_point t) {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    };
    std::error_code ec;
    r.input_bytes = fs::file_size(job.input, ec);
    if (!force && fs::exists(job.output, ec)) {
        r.error = "output " + job.output + " exists (use --force to overwrite)";
        r.exit_code = kExitCannotWrite;
        return r;
    }
    SourceMesh mesh;
    auto t = std::chrono::steady_clock::now();
    if (!importMesh(job.input, &mesh, &r.error)) {
        r.exit_code = kExitFailed;
        return r;
    }
    const double read_s = seconds_since(t);
    ConvertSettings settings = base;
    settings.source_name = fs::path(job.input).filename().string();
    PreparedMesh prepared;
    if (!prepareMesh(mesh, settings, &prepared, &r.stats, &r.error)) {
        r.exit_code = kExitFailed;
        return r;
    }
    r.stats.read_s = read_s;
    t = std::chrono::steady_clock::now();
    std::string error;
    const std::vector<uint8_t> bytes = serializeIvm(prepared, &error);
    if (bytes.empty()) {
        r.error = error;
        r.exit_code = kExitInternal;
        return r;
    }
    const fs::path parent = fs::path(job.output).parent_path();
    if (!parent.empty()) fs::create_directories(parent, ec);
    if (writeFileAtomic(job.output, bytes, force, &error) != WriteStatus::kOk) {
        r.error = "cannot write " + job.output + ": " + error;
        r.exit_code = kExitCannotWrite;
        return r;
    }
    r.stats.write_s = seconds_since(t);
    r.output_bytes = bytes.size();
    r.ok = true;
    r.seconds = seconds_since(start);
    return r;
}

std::string humanBytes(uint64_t b) {
    char buf[32];
    if (b >= (1u << 20))
        std::snprintf(buf, sizeof buf, "%.1f MiB", b / 1048576.0);
    else if (b >= 1024)
        std::snprintf(buf, sizeof buf, "%.1f KiB", b / 1024.0);
    else
        std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(b));
    return buf;
}

nlohmann::json statsJson(const ConvertStats& s) {
    nlohmann::json worst = nlohmann::json::array();
    for (const auto& w : s.worst_triangles) worst.push_back({{"source_triangle", w.first}, {"error_bound", w.second}});
    return {{"source_triangles", s.source_triangles},
            {"source_vertices", s.source_vertices},
            {"degenerate",
             {{"zero_area", s.zero_area},
              {"repeated_index", s.repeated_index},
              {"non_finite", s.non_finite},
              {"unrepresentable", s.unrepresentable}}},
            {"skipped", {{"lines", s.skipped_lines}, {"points", s.skipped_points}}},
            {"clusters", s.clusters},
            {"origin_retries", s.origin_retries},
            {"conditioning",
             {{"error_bound_max", s.error_bound_max},
              {"error_bound_p99", s.error_bound_p99},
              {"above_1e-5", s.ill_conditioned},
              {"worst", worst}}},
            {"seconds",
             {{"read", s.read_s},
              {"clean", s.clean_s},
              {"cluster", s.cluster_s},
              {"reorigin", s.reorigin_s},
              {"exact_check", s.exact_check_s},
              {"ivm", s.ivm_s},
              {"bvh", s.bvh_s},
              {"write", s.write_s}}}};
}

int runConvert(const ConvertOptions& o) {
    ConvertSettings settings;
    settings.origin = o.origin == "global" ? OriginMode::kGlobal : OriginMode::kLocal;
    settings.record_format = o.record == "ivm9" ? IVM_RECORD_IVM9 : IVM_RECORD_IVM12;
    settings.cluster_triangles = o.cluster_triangles;
    settings.bvh = !o.no_bvh;
    settings.bvh_format = o.bvh == "one-level" ? IVM_BVH_FORMAT_WIDE8_FLAT : IVM_BVH_FORMAT_WIDE8;

    std::vector<std::string> missing;
    const auto files = expandInputs(o.inputs, &missing);
    for (const std::string& m : missing) reportError(m, "no such file (or the pattern matched nothing)");

    // -o FILE for a single input file; -o DIR (existing directory, trailing '/', or several inputs)
    // mirrors the input tree; no -o writes beside each input.
    std::error_code ec;
    const bool single_file_input = files.size() == 1 && o.inputs.size() == 1 && !fs::is_directory(o.inputs[0], ec);
    const bool output_is_dir = !o.output.empty() && (fs::is_directory(o.output, ec) || o.output.back() == '/' ||
                                                     !single_file_input);
    std::vector<Job> jobs;
    for (const auto& [input, relative] : files) {
        std::string out;
        if (o.output.empty())
            out = fs::path(input).replace_extension(".ivm").string();
        else if (output_is_dir)
            out = (fs::path(o.output) / relative).replace_extension(".ivm").string();
        else
            out = o.output;
        jobs.push_back({input, out});
    }

    std::vector<JobResult> results(jobs.size());
    std::atomic<size_t> next{0};
    std::atomic<bool> stop{false};
    std::atomic<size_t> done{0};
    const bool tty = ::isatty(2) != 0;
    auto worker = [&]() {
        for (size_t i; !stop && (i = next++) < jobs.size();) {
            results[i] = runJob(jobs[i], settings, o.force);
            const JobResult& r = results[i];
            const size_t n = ++done;
            if (r.ok) {
                char line[512];
                std::snprintf(line, sizeof line, "%s%s (%s) -> %s (%s)  %llu tris  %.2f s\n", tty ? "\r\033[K" : "",
                              jobs[i].input.c_str(), humanBytes(r.input_bytes).c_str(), jobs[i].output.c_str(),
                              humanBytes(r.output_bytes).c_str(),
                              static_cast<unsigned long long>(r.stats.source_triangles), r.seconds);
                writeStderr(line);
            } else {
                if (tty) writeStderr("\r\033[K");
                reportError(jobs[i].input, r.error);
                if (o.fail_fast) stop = true;
            }
            if (tty && n < jobs.size()) {
                char bar[128];
                std::snprintf(bar, sizeof bar, "[%zu/%zu] converting...", n, jobs.size());
                writeStderr(bar);
            }
        }
    };
    const int threads = std::max(1, std::min<int>(o.jobs, static_cast<int>(jobs.size())));
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();

    size_t ok = 0, failed = 0, skipped = 0;
    int exit_code = missing.empty() ? kExitOk : kExitFailed;
    nlohmann::json report_files = nlohmann::json::array();
    std::vector<std::string> failures;
    for (size_t i = 0; i < jobs.size(); ++i) {
        const JobResult& r = results[i];
        const bool ran = r.ok || !r.error.empty();
        if (!ran) {
            ++skipped;
            continue;
        }
        if (r.ok) {
            ++ok;
        } else {
            ++failed;
            failures.push_back(jobs[i].input + ": " + r.error);
            if (exit_code == kExitOk || r.exit_code == kExitCannotWrite) exit_code = r.exit_code;
        }
        nlohmann::json entry = {{"input", jobs[i].input}, {"output", jobs[i].output}, {"ok", r.ok}};
        if (!r.ok) entry["error"] = r.error;
        if (r.ok) {
            entry["stats"] = statsJson(r.stats);
            entry["input_bytes"] = r.input_bytes;
            entry["output_bytes"] = r.output_bytes;
        }
        report_files.push_back(entry);
    }
    std::string summary = "ivm: converted " + std::to_string(ok) + " of " + std::to_string(jobs.size()) + " files";
    if (failed) summary += ", " + std::to_string(failed) + " failed";
    if (skipped) summary += ", " + std::to_string(skipped) + " not attempted (--fail-fast)";
    if (!missing.empty()) summary += ", " + std::to_string(missing.size()) + " inputs not found";
    summary += "\n";
    for (const std::string& f : failures) summary += "  failed: " + f + "\n";
    writeStderr(summary);
    if (jobs.empty() && missing.empty()) {
        reportError("", "no mesh files found in the inputs");
        exit_code = kExitFailed;
    }

    if (!o.report_path.empty()) {
        const nlohmann::json report = {{"generator", generatorName()},
                                       {"schema_version", 1},
                                       {"files", report_files},
                                       {"summary", {{"files", jobs.size()}, {"converted", ok}, {"failed", failed}}}};
        const std::string text = report.dump(2) + "\n";
        std::string error;
        if (writeFileAtomic(o.report_path, std::vector<uint8_t>(text.begin(), text.end()), true, &error) !=
            WriteStatus::kOk) {
            reportError(o.report_path, "cannot write report", error);
            return kExitCannotWrite;
        }
    }
    return exit_code;
}

}  // namespace

CLI::App* addConvertCommand(CLI::App& app, int* exit_code) {
    CLI::App* cmd = app.add_subcommand("convert", "Convert meshes (OBJ, PLY, OFF, STL, glTF/GLB, Draco) to verified .ivm files.");
    cmd->footer(
        "Examples:\n"
        "  ivm convert bunny.ply -o bunny.ivm\n"
        "  ivm convert models/ -o out/ -j 2 --report report.json\n"
        "Every output is proved free of planes through their origin (exact predicates) and re-validated\n"
        "before it is renamed into place; a failed file never leaves a partial output.");
    auto o = std::make_shared<ConvertOptions>();
    cmd->add_option("inputs", o->inputs, "Mesh files, directories (searched recursively) or glob patterns")->required();
    cmd->add_option("-o,--output", o->output,
                    "Output file (one input) or directory (mirrors the input tree) (default: beside each input)");
    cmd->add_option("-j,--jobs", o->jobs, "Files converted in parallel (default: 1)")->check(CLI::Range(1, 256));
    cmd->add_flag("--force", o->force, "Overwrite existing outputs (default: refuse)");
    cmd->add_flag("--fail-fast", o->fail_fast, "Stop at the first failed file (default: keep going)");
    cmd->add_flag("--no-bvh", o->no_bvh,
                  "Store no acceleration structure (BVHN); tracers then build one at load (default: store it)");
    cmd->add_option("--bvh", o->bvh,
                    "two-level: BVHN format 1, a tree over clusters and one per cluster; one-level: format 2, one "
                    "tree whose leaves name their cluster (default: one-level)")
        ->check(CLI::IsMember({"two-level", "one-level"}));
    cmd->add_option("--report", o->report_path, "Write a JSON report with per-file results and phase timings");
    cmd->add_option("--origin", o->origin, "local: an origin per cluster; global: one for the mesh (default: local)")
        ->check(CLI::IsMember({"local", "global"}));
    cmd->add_option("--record", o->record, "ivm12: store q' too; ivm9: the minimal record (default: ivm12)")
        ->check(CLI::IsMember({"ivm9", "ivm12"}));
    cmd->add_option("--cluster-size", o->cluster_triangles,
                    "Most triangles per cluster (default: " + std::to_string(ConvertSettings{}.cluster_triangles) +
                        ", range 1..65536)")
        ->check(CLI::Range(1u, 65536u));
    cmd->callback([=]() { *exit_code = runConvert(*o); });
    return cmd;
}

}  // namespace ivm
