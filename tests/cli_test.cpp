// The ivm command as a user meets it: exit codes, messages, JSON documents, batches, no partial files.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <csignal>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "ivm.h"
#include "support/example_file.h"
#include "support/loader_checks.h"
#include "support/run_command.h"
#include "support/simple_bvh.h"

extern char** environ;

namespace fs = std::filesystem;
using ivm::test::ivmBinary;
using ivm::test::runCommand;
using ivm::test::scratchDirectory;

namespace {

std::vector<uint8_t> readBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}
void writeBytes(const std::string& path, const std::vector<uint8_t>& b) {
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), b.size());
}

const std::string kSample = std::string(IVM_SOURCE_DIR) + "/samples/knot.obj";

// The sample converted once for the whole file.
class Cli : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = scratchDirectory("cli");
        knot_ = dir_ + "/knot.ivm";
        const auto r = runCommand({ivmBinary(), "convert", kSample, "-o", knot_});
        ASSERT_EQ(r.exit_code, 0) << r.err;
    }
    static void TearDownTestSuite() { fs::remove_all(dir_); }
    static std::string dir_, knot_;
};
std::string Cli::dir_, Cli::knot_;

TEST_F(Cli, VersionNamesToolAndFormat) {
    const auto r = runCommand({ivmBinary(), "--version"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find("ivm 0.1.0"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("format 1.1"), std::string::npos) << r.out;
}

TEST_F(Cli, UsageErrorsExitTwo) {
    EXPECT_EQ(runCommand({ivmBinary()}).exit_code, 2);
    EXPECT_EQ(runCommand({ivmBinary(), "check"}).exit_code, 2);
    const auto r = runCommand({ivmBinary(), "check", knot_, "--no-such-option"});
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_NE(r.err.find("ivm: error:"), std::string::npos) << r.err;
    EXPECT_EQ(runCommand({ivmBinary(), "help", "no-such-command"}).exit_code, 2);
}

TEST_F(Cli, HelpStatesDefaultsAndExitCodes) {
    const auto r = runCommand({ivmBinary(), "help", "convert"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find("default: local"), std::string::npos) << r.out;
    const auto top = runCommand({ivmBinary(), "--help"});
    EXPECT_NE(top.out.find("Exit codes"), std::string::npos) << top.out;
}

TEST_F(Cli, CheckAcceptsConvertedSample) {
    const auto r = runCommand({ivmBinary(), "check", knot_});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("valid"), std::string::npos);
    EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST_F(Cli, InspectJsonHasTheDocumentedKeys) {
    const auto r = runCommand({ivmBinary(), "inspect", knot_, "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto doc = nlohmann::json::parse(r.out);
    for (const char* key : {"format_version", "triangles", "vertices", "clusters", "sections", "generator"})
        EXPECT_TRUE(doc.contains(key)) << key;
    EXPECT_EQ(doc["format_version"], "1.2");  // the converter's default BVHN is format 2, a 1.2 feature
    EXPECT_EQ(doc["triangles"], 9600);  // 4,800 quads
    EXPECT_GT(doc["clusters"].get<int>(), 1);
    EXPECT_EQ(doc["frame"]["origin_mode"], "local");
}

// A converted file carries BVHN (format/SPEC.md 6.9): inspect summarises it, --dump interprets it.
TEST_F(Cli, InspectShowsTheStoredBvh) {
    const auto j = runCommand({ivmBinary(), "inspect", knot_, "--json"});
    ASSERT_EQ(j.exit_code, 0) << j.err;
    const auto doc = nlohmann::json::parse(j.out);
    ASSERT_TRUE(doc.contains("bvh"));
    if (doc["bvh"]["format"] == "wide8_flat") {  // the converter's format 2 (its keys: BvhFormat2IsInspected)
        EXPECT_GE(doc["bvh"]["nodes"].get<int>(), 1);
    } else {
        EXPECT_EQ(doc["bvh"]["format"], "wide8");
        EXPECT_GE(doc["bvh"]["top_nodes"].get<int>(), 1);
        EXPECT_EQ(doc["bvh"]["cluster_refs"], doc["clusters"]);  // the knot has no all-degenerate cluster
    }
    EXPECT_LE(doc["bvh"]["max_leaf_triangles"].get<int>(), 8);
    const auto d = runCommand({ivmBinary(), "inspect", std::string(IVM_SOURCE_DIR) + "/tests/fuzz/corpus/bvh.ivm", "--dump"});
    ASSERT_EQ(d.exit_code, 0) << d.err;
    EXPECT_NE(d.out.find("BVHN payload: header and 4 8-wide nodes"), std::string::npos) << d.out;
    EXPECT_NE(d.out.find("cluster 0 root 2"), std::string::npos) << d.out;
}

// A BVHN of format 2 (format/SPEC.md 6.9.1; here the tests' simple builder's, over the knot): check
// validates it, inspect counts it, --dump decodes its leaves.
TEST_F(Cli, BvhFormat2IsInspected) {
    const std::vector<uint8_t> knot = readBytes(knot_);
    ivm_file f;
    ASSERT_EQ(ivm_parse(knot.data(), knot.size(), &f, nullptr), IVM_OK);
    std::string error;
    const std::vector<uint8_t> flat = ivm::test::withSimpleFlatBvh(f, 4, &error);
    ASSERT_FALSE(flat.empty()) << error;
    const std::string path = dir_ + "/knot_flat.ivm";
    writeBytes(path, flat);
    const auto c = runCommand({ivmBinary(), "check", path});
    EXPECT_EQ(c.exit_code, 0) << c.err;

    ASSERT_EQ(ivm_parse(flat.data(), flat.size(), &f, nullptr), IVM_OK);
    const auto j = runCommand({ivmBinary(), "inspect", path, "--json"});
    ASSERT_EQ(j.exit_code, 0) << j.err;
    const auto bvh = nlohmann::json::parse(j.out)["bvh"];
    EXPECT_EQ(bvh["format"], "wide8_flat");
    EXPECT_EQ(bvh["nodes"], f.bvh_element_count - 1);
    EXPECT_EQ(bvh["depth"], f.bvh->top_depth);
    EXPECT_EQ(bvh["max_leaf_triangles"], 4);
    // The builder cuts each cluster into leaves of 4 in file order and keeps them together in the walk.
    uint64_t leaves = 0;
    for (uint32_t c = 0; c < f.cluster_count; ++c) leaves += (f.clusters[c].triangle_count + 3) / 4;
    EXPECT_EQ(bvh["leaves"], leaves);
    EXPECT_EQ(bvh["cluster_runs"], f.cluster_count);  // the knot has no all-degenerate cluster
    EXPECT_GT(bvh["mean_leaf_triangles"].get<double>(), 1.0);
    EXPECT_LE(bvh["mean_leaf_triangles"].get<double>(), 4.0);
    const auto h = runCommand({ivmBinary(), "inspect", path});
    ASSERT_EQ(h.exit_code, 0) << h.err;
    EXPECT_NE(h.out.find("bvh         8-wide one level (format 2), " + std::to_string(f.bvh_element_count - 1) + " nodes"),
              std::string::npos)
        << h.out;
    EXPECT_NE(h.out.find(std::to_string(f.cluster_count) + " cluster runs"), std::string::npos) << h.out;

    const std::string small = dir_ + "/example_flat.ivm";
    writeBytes(small, ivm::test::flatExampleBytes());
    const auto d = runCommand({ivmBinary(), "inspect", small, "--dump"});
    ASSERT_EQ(d.exit_code, 0) << d.err;
    EXPECT_NE(d.out.find("BVHN payload (format 2, one tree in the mesh frame): header and 2 8-wide nodes"), std::string::npos)
        << d.out;
    EXPECT_NE(d.out.find("node 1 child slots 0-3: node 2; cluster 1 triangles 2+1; empty; empty"), std::string::npos) << d.out;
    EXPECT_NE(d.out.find("node 2 child slots 0-3: cluster 0 triangles 0+1; cluster 0 triangles 1+1; empty; empty"),
              std::string::npos)
        << d.out;

    // inspect only parses: a node linked twice (node 1's leaf turned into a second link to node 2) is
    // counted but not walked, so that no crafted file can make the walk repeat subtrees without end.
    std::vector<uint8_t> twice = ivm::test::flatExampleBytes();
    const size_t root = ivm::test::payloadOf(twice, IVM_SECTION_BVHN) + IVM_BVH_STRIDE;
    ivm::test::put32(twice, root + IVM_BVH_NODE_CHILD_OFFSET + 4, 2);
    ivm::test::put32(twice, root + IVM_BVH_NODE_META_OFFSET + 4, IVM_BVH_META_INNER);
    const std::string bad = dir_ + "/linked_twice.ivm";
    writeBytes(bad, twice);
    const auto w = runCommand({ivmBinary(), "inspect", bad});
    ASSERT_EQ(w.exit_code, 0) << w.err;
    EXPECT_NE(w.out.find("links not followed (run 'ivm check')"), std::string::npos) << w.out;
    EXPECT_EQ(runCommand({ivmBinary(), "check", bad}).exit_code, 1);
}

TEST_F(Cli, CheckNamesFileRuleAndCode) {
    std::vector<uint8_t> bytes = readBytes(knot_);
    const std::string bad = dir_ + "/truncated.ivm";
    bytes.resize(bytes.size() - 1);
    writeBytes(bad, bytes);
    const auto r = runCommand({ivmBinary(), "check", knot_, bad});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("ivm: error: " + bad + ": "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("IVM_ERROR_TRUNCATED, rule 2"), std::string::npos) << r.err;

    const auto j = runCommand({ivmBinary(), "check", knot_, bad, "--json"});
    EXPECT_EQ(j.exit_code, 1);
    const auto doc = nlohmann::json::parse(j.out);
    ASSERT_EQ(doc["files"].size(), 2u);
    EXPECT_TRUE(doc["files"][0]["valid"]);
    EXPECT_FALSE(doc["files"][1]["valid"]);
    EXPECT_EQ(doc["files"][1]["issues"]["messages"][0]["code"], "IVM_ERROR_TRUNCATED");
    EXPECT_EQ(doc["files"][1]["issues"]["messages"][0]["severity"], "error");
    EXPECT_EQ(doc["summary"]["invalid"], 1);
}

TEST_F(Cli, CheckReportsUnreadableInputs) {
    const auto missing = runCommand({ivmBinary(), "check", dir_ + "/nope.ivm"});
    EXPECT_EQ(missing.exit_code, 1);
    EXPECT_NE(missing.err.find("cannot open"), std::string::npos) << missing.err;
    const auto directory = runCommand({ivmBinary(), "check", dir_});
    EXPECT_EQ(directory.exit_code, 1);
    const std::string empty = dir_ + "/empty.ivm";
    writeBytes(empty, {});
    EXPECT_EQ(runCommand({ivmBinary(), "check", empty}).exit_code, 1);
}

// Whatever bytes it is given, check never crashes: truncations and random mutations of a real file.
TEST_F(Cli, CheckSurvivesTruncationsAndMutations) {
    const std::vector<uint8_t> bytes = readBytes(knot_);
    std::mt19937 rng(2026);
    const std::string path = dir_ + "/mutant.ivm";
    int rejected = 0;
    for (int i = 0; i < 150; ++i) {
        std::vector<uint8_t> m = bytes;
        if (i % 3 == 0) {
            m.resize(std::uniform_int_distribution<size_t>(0, bytes.size() - 1)(rng));
        } else {
            const int edits = 1 + i % 4;
            for (int e = 0; e < edits; ++e) {
                // Half of the edits hit the header and table, where structure lives.
                const size_t limit = (e % 2) ? 64 + 48 * 16 : m.size();
                m[std::uniform_int_distribution<size_t>(0, std::min(limit, m.size()) - 1)(rng)] ^=
                    static_cast<uint8_t>(1u << (rng() % 8));
            }
        }
        writeBytes(path, m);
        const auto r = runCommand({ivmBinary(), "check", path});
        ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 1) << "exit " << r.exit_code << " on mutant " << i;
        rejected += r.exit_code == 1;
    }
    EXPECT_EQ(rejected, 150);  // every truncation and every bit flip is caught by a checksum or a rule
}

}  // namespace

namespace {

// The worked example of format/SPEC.md is what the tool prints for the checked-in example file.
TEST(CliDump, SpecExampleIsTheToolsDump) {
    const auto r = runCommand({ivmBinary(), "inspect", std::string(IVM_SOURCE_DIR) + "/tests/data/example.ivm", "--dump"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::ifstream in(std::string(IVM_SOURCE_DIR) + "/format/SPEC.md");
    const std::string spec((std::istreambuf_iterator<char>(in)), {});
    EXPECT_NE(spec.find("```text\n" + r.out + "```\n"), std::string::npos)
        << "format/SPEC.md's example differs from 'ivm inspect --dump tests/data/example.ivm'";
}

// Section 13 also shows the summary `ivm inspect tests/data/example.ivm` prints, between its own
// markers; the path is printed as given, so the test gives the relative one by stripping the source
// directory from the output. With IVM_UPDATE_EXAMPLE=1 (as for the dump, spec_test.cpp) it rewrites
// the block instead; review the diff.
TEST(CliDump, SpecExampleSummaryIsTheToolsInspect) {
    const std::string source = std::string(IVM_SOURCE_DIR) + "/";
    const auto r = runCommand({ivmBinary(), "inspect", source + "tests/data/example.ivm"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::string out = r.out;
    for (size_t at; (at = out.find(source)) != std::string::npos;) out.erase(at, source.size());
    const std::string expected = "```text\n$ ivm inspect tests/data/example.ivm\n" + out + "```\n";

    const std::string path = source + "format/SPEC.md";
    std::string spec;
    {
        std::ifstream in(path);
        spec.assign(std::istreambuf_iterator<char>(in), {});
    }
    const std::string begin_marker = "<!-- example-inspect:begin -->\n", end_marker = "<!-- example-inspect:end -->";
    const size_t begin = spec.find(begin_marker);
    ASSERT_NE(begin, std::string::npos) << "no " << begin_marker << " in " << path;
    const size_t body = begin + begin_marker.size();
    const size_t end = spec.find(end_marker, body);
    ASSERT_NE(end, std::string::npos) << "no " << end_marker << " after the begin marker";
    const char* update = std::getenv("IVM_UPDATE_EXAMPLE");
    if (update && *update && std::string(update) != "0") {
        spec.replace(body, end - body, expected);
        std::ofstream(path, std::ios::binary | std::ios::trunc) << spec;
        return;
    }
    EXPECT_EQ(spec.substr(body, end - body), expected)
        << "format/SPEC.md's inspect summary differs from 'ivm inspect tests/data/example.ivm'; rerun with "
           "IVM_UPDATE_EXAMPLE=1 and review the diff";
}

}  // namespace

namespace {

// An interrupted conversion exits 130 and leaves no partial output: no temporary file, and any
// output that exists is whole and valid. The signal lands wherever it lands; the test asserts what
// must hold at every point, not when it arrives.
TEST(CliInterrupt, LeavesNoPartialOutput) {
    const std::string dir = scratchDirectory("interrupt");
    const std::string mesh = dir + "/grid.obj";
    {
        std::ofstream obj(mesh);
        const int n = 500;  // 500,000 triangles: a conversion that takes most of a second
        for (int y = 0; y <= n; ++y)
            for (int x = 0; x <= n; ++x) obj << "v " << x << ' ' << y << ' ' << ((x * 7 + y * 3) % 5) * 0.1 << '\n';
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x) {
                const int a = y * (n + 1) + x + 1;
                obj << "f " << a << ' ' << a + 1 << ' ' << a + n + 2 << ' ' << a + n + 1 << '\n';
            }
    }
    int interrupted = 0;
    for (int delay_ms : {80, 250}) {
        const std::string out_dir = dir + "/out" + std::to_string(delay_ms);
        fs::create_directories(out_dir);
        const std::string out = out_dir + "/grid.ivm";
        std::vector<std::string> args = {ivmBinary(), "convert", mesh, "-o", out};
        std::vector<char*> argv;
        for (std::string& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        pid_t pid;
        ASSERT_EQ(posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ), 0);
        ::usleep(delay_ms * 1000);
        ::kill(pid, SIGINT);
        int status = 0;
        ASSERT_EQ(::waitpid(pid, &status, 0), pid);
        // A signal that arrives before main() installs the handler ends the process by the default
        // action; nothing can have been written yet, and the checks below still hold.
        const bool before_handler = WIFSIGNALED(status) && WTERMSIG(status) == SIGINT;
        ASSERT_TRUE(WIFEXITED(status) || before_handler) << "ended by signal " << WTERMSIG(status);
        const int code = before_handler ? 130 : WEXITSTATUS(status);
        EXPECT_TRUE(code == 130 || code == 0) << code;
        interrupted += code == 130;
        for (const auto& e : fs::directory_iterator(out_dir))
            EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
        if (fs::exists(out)) EXPECT_EQ(runCommand({ivmBinary(), "check", "--quick", out}).exit_code, 0);
    }
    EXPECT_GT(interrupted, 0);
    fs::remove_all(dir);
}

}  // namespace
