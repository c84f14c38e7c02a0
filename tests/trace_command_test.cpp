// `ivm trace` as a user meets it: HITS records that are the batch API's and the float64 reference's
// answers, the same bytes for any --threads, the documented JSON keys, and bad inputs refused with
// the documented exit codes and no HITS file.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "batch.h"
#include "support/random_rays.h"
#include "support/run_command.h"
#include "support/tracer_meshes.h"

namespace fs = std::filesystem;

namespace ivm {
namespace {

using test::ivmBinary;
using test::runCommand;

std::string readFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}
void writeFile(const std::string& path, const void* data, size_t size) {
    std::ofstream(path, std::ios::binary).write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
}

// A sphere far from the origin written as an .ivm file, and a RAYS file around it.
class TraceCommand : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = test::scratchDirectory("trace_command");
        const double center[3] = {0.1, 0.2, -0.3}, translation[3] = {-3.0e5, 2.5e4, 7.0e5};
        test::BuildOptions options;
        double world_center[3];
        for (int k = 0; k < 3; ++k) {
            options.translation[k] = translation[k];
            world_center[k] = translation[k] + center[k];
        }
        file_ = new test::LoadedFile;
        ASSERT_TRUE(test::load(test::buildMesh(test::icosphere(3, center, 1.0), options), file_));
        ivm_ = dir_ + "/sphere.ivm";
        writeFile(ivm_, file_->bytes.data(), file_->bytes.size());
        rays_ = new std::vector<RayRecord>(test::randomRayRecords(world_center, 1.0, 8000, 51));
        rays_path_ = dir_ + "/rays.bin";
        writeFile(rays_path_, rays_->data(), rays_->size() * sizeof(RayRecord));
    }
    static void TearDownTestSuite() {
        fs::remove_all(dir_);
        delete rays_;
        delete file_;
    }
    static std::string dir_, ivm_, rays_path_;
    static test::LoadedFile* file_;
    static std::vector<RayRecord>* rays_;
};
std::string TraceCommand::dir_, TraceCommand::ivm_, TraceCommand::rays_path_;
test::LoadedFile* TraceCommand::file_ = nullptr;
std::vector<RayRecord>* TraceCommand::rays_ = nullptr;

std::vector<HitRecord> asHits(const std::string& bytes) {
    std::vector<HitRecord> hits(bytes.size() / sizeof(HitRecord));
    std::memcpy(hits.data(), bytes.data(), hits.size() * sizeof(HitRecord));
    return hits;
}

TEST_F(TraceCommand, HitsAreTheBatchApisAndTheReferences) {
    const std::string hits_path = dir_ + "/hits.bin";
    const auto r = runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", hits_path, "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string bytes = readFile(hits_path);
    ASSERT_EQ(bytes.size(), rays_->size() * 16);
    const std::vector<HitRecord> hits = asHits(bytes);

    const Tracer tracer(file_->file);
    std::vector<HitRecord> expected(rays_->size());
    BatchStats stats;
    intersectBatch(tracer, rays_->data(), rays_->size(), expected.data(), {1}, &stats);
    EXPECT_EQ(0, std::memcmp(expected.data(), hits.data(), bytes.size()));

    uint64_t agree = 0, same = 0, both = 0;
    for (size_t i = 0; i < hits.size(); ++i) {
        const Ray ray = toRay((*rays_)[i]);
        const test::RefHit ref = test::referenceIntersect(file_->file, ray.origin, ray.dir, ray.tnear, ray.tfar);
        const bool hit = hits[i].prim != kNoHit;
        EXPECT_EQ(hit, std::isfinite(hits[i].t)) << i;
        agree += ref.hit == hit;
        if (ref.hit && hit) {
            ++both;
            if (file_->file.source_triangles[ref.triangle] == hits[i].prim) {
                ++same;
                // docs/tracer.md's bounds: t 4e-6 relative (+ float32 rounding), u, v 1.4e-4.
                EXPECT_NEAR(hits[i].t, ref.t, 4.1e-6 * ref.t) << i;
                EXPECT_NEAR(hits[i].u, ref.u, 1.4e-4) << i;
                EXPECT_NEAR(hits[i].v, ref.v, 1.4e-4) << i;
            }
        }
    }
    // As in batch_test: at most one ray in 10^4 through an edge may differ.
    EXPECT_GE(double(agree) / hits.size(), 0.9999);
    EXPECT_GE(double(same) / both, 0.9999);

    const nlohmann::json doc = nlohmann::json::parse(r.out);
    EXPECT_EQ(doc["rays"], rays_->size());
    EXPECT_EQ(doc["hits"], stats.hits);
    EXPECT_EQ(doc["invalid_rays"], 0);
    EXPECT_EQ(doc["backend"], "cpu");
    EXPECT_EQ(doc["query"], "closest");
    for (const char* key : {"load_s", "trace_s", "mrays_s", "write_s"}) {
        ASSERT_TRUE(doc.contains(key)) << key;
        EXPECT_GE(doc[key].get<double>(), 0.0) << key;
    }
    EXPECT_TRUE(doc.contains("generator"));
    EXPECT_EQ(doc["schema_version"], 1);
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1);  // one line
}

// --refine-t: the refined tracer's records (Tracer::Settings::refine_t), on rays that start just in
// front of the sphere (t about 1e-3, where the refinement applies), and refused with another backend.
TEST_F(TraceCommand, RefineTGivesTheRefinedTracersRecordsOnTheCpuOnly) {
    const Tracer plain(file_->file);
    std::vector<HitRecord> first(rays_->size());
    intersectBatch(plain, rays_->data(), rays_->size(), first.data());
    std::vector<RayRecord> near;
    for (size_t i = 0; i < rays_->size(); ++i) {
        if (first[i].prim == kNoHit) continue;
        RayRecord r = (*rays_)[i];
        for (int k = 0; k < 3; ++k) r.origin[k] = static_cast<float>(r.origin[k] + (double(first[i].t) - 1e-3) * r.dir[k]);
        near.push_back(r);
    }
    ASSERT_GT(near.size(), 1000u);
    const std::string rays_path = dir_ + "/near_rays.bin", hits_path = dir_ + "/near_hits.bin";
    writeFile(rays_path, near.data(), near.size() * sizeof(RayRecord));
    const auto r = runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path, "--hits", hits_path, "--refine-t", "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::vector<HitRecord> hits = asHits(readFile(hits_path));
    ASSERT_EQ(hits.size(), near.size());
    Tracer::Settings s;
    s.refine_t = true;
    const Tracer refined(file_->file, s);
    std::vector<HitRecord> expected(near.size()), unrefined(near.size());
    intersectBatch(refined, near.data(), near.size(), expected.data());
    intersectBatch(plain, near.data(), near.size(), unrefined.data());
    EXPECT_EQ(0, std::memcmp(expected.data(), hits.data(), hits.size() * sizeof(HitRecord)));
    size_t changed = 0;
    for (size_t i = 0; i < near.size(); ++i) changed += hits[i].t != unrefined[i].t;
    EXPECT_GT(changed, near.size() / 10);  // the flag reached the tracer
    EXPECT_EQ(nlohmann::json::parse(r.out)["refine_t"], true);

    fs::remove(hits_path);
    const auto v = runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path, "--hits", hits_path, "--refine-t",
                               "--backend", "vulkan"});
    EXPECT_EQ(v.exit_code, 2);
    EXPECT_NE(v.err.find("--refine-t"), std::string::npos) << v.err;
    EXPECT_FALSE(fs::exists(hits_path));
}

TEST_F(TraceCommand, OcclusionAndThreadsGiveTheSameBytes) {
    const std::string one = dir_ + "/occ1.bin", two = dir_ + "/occ2.bin";
    ASSERT_EQ(runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", one, "--occlusion", "--threads", "1"})
                  .exit_code,
              0);
    ASSERT_EQ(runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", two, "--occlusion", "--threads", "2"})
                  .exit_code,
              0);
    const std::string bytes = readFile(one);
    EXPECT_EQ(bytes, readFile(two));
    const Tracer tracer(file_->file);
    const std::vector<HitRecord> hits = asHits(bytes);
    ASSERT_EQ(hits.size(), rays_->size());
    size_t occluded = 0;
    for (size_t i = 0; i < hits.size(); ++i) {
        const bool expected = tracer.occluded(toRay((*rays_)[i]));
        EXPECT_EQ(hits[i].t, expected ? -INFINITY : INFINITY) << i;
        EXPECT_EQ(hits[i].prim, kNoHit);
        occluded += expected;
    }
    EXPECT_GT(occluded, 0u);

    const std::string c1 = dir_ + "/c1.bin", c2 = dir_ + "/c2.bin";
    ASSERT_EQ(runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", c1, "--threads", "1"}).exit_code, 0);
    ASSERT_EQ(runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", c2, "--threads", "2"}).exit_code, 0);
    EXPECT_EQ(readFile(c1), readFile(c2));
}

TEST_F(TraceCommand, NonFiniteRaysAreCountedMisses) {
    std::vector<RayRecord> rays(rays_->begin(), rays_->begin() + 4);
    rays[1].origin[0] = std::numeric_limits<float>::quiet_NaN();
    rays[2].dir[2] = INFINITY;
    const std::string in = dir_ + "/bad_rays.bin", out = dir_ + "/bad_hits.bin";
    writeFile(in, rays.data(), rays.size() * sizeof(RayRecord));
    const auto r = runCommand({ivmBinary(), "trace", ivm_, "--rays", in, "--hits", out, "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(nlohmann::json::parse(r.out)["invalid_rays"], 2);
    EXPECT_NE(r.err.find("ivm: warning: " + in + ": 2 of 4 rays"), std::string::npos) << r.err;
    const std::vector<HitRecord> hits = asHits(readFile(out));
    ASSERT_EQ(hits.size(), 4u);
    for (int i : {1, 2}) {
        EXPECT_EQ(hits[i].t, INFINITY);
        EXPECT_EQ(hits[i].prim, kNoHit);
    }
}

TEST_F(TraceCommand, EmptyRaysGiveEmptyHits) {
    const std::string in = dir_ + "/empty_rays.bin", out = dir_ + "/empty_hits.bin";
    writeFile(in, "", 0);
    const auto r = runCommand({ivmBinary(), "trace", ivm_, "--rays", in, "--hits", out, "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::exists(out));
    EXPECT_EQ(fs::file_size(out), 0u);
    EXPECT_EQ(nlohmann::json::parse(r.out)["rays"], 0);
}

TEST_F(TraceCommand, BadInputsAreRefusedWithoutOutput) {
    const std::string out = dir_ + "/refused.bin";
    // RAYS not a multiple of 32 bytes.
    const std::string ragged = dir_ + "/ragged.bin";
    writeFile(ragged, rays_->data(), 3 * sizeof(RayRecord) + 12);
    auto r = runCommand({ivmBinary(), "trace", ivm_, "--rays", ragged, "--hits", out});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("ivm: error: " + ragged + ": not a whole number of 32-byte ray records (108 bytes"),
              std::string::npos)
        << r.err;
    // Missing RAYS and missing .ivm.
    r = runCommand({ivmBinary(), "trace", ivm_, "--rays", dir_ + "/nope.bin", "--hits", out});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("ivm: error: " + dir_ + "/nope.bin: cannot open"), std::string::npos) << r.err;
    r = runCommand({ivmBinary(), "trace", dir_ + "/nope.ivm", "--rays", rays_path_, "--hits", out});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("ivm: error: " + dir_ + "/nope.ivm: cannot open"), std::string::npos) << r.err;
    // A damaged .ivm: one payload byte flipped breaks its section checksum.
    std::string damaged_bytes(file_->bytes.begin(), file_->bytes.end());
    damaged_bytes[damaged_bytes.size() - 100] ^= 0x40;
    const std::string damaged = dir_ + "/damaged.ivm";
    writeFile(damaged, damaged_bytes.data(), damaged_bytes.size());
    r = runCommand({ivmBinary(), "trace", damaged, "--rays", rays_path_, "--hits", out});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("ivm: error: " + damaged + ": "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("IVM_ERROR_"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out));
    // An unwritable HITS path.
    r = runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", dir_ + "/no/such/dir/hits.bin"});
    EXPECT_EQ(r.exit_code, 4);
    EXPECT_NE(r.err.find("ivm: error: " + dir_ + "/no/such/dir/hits.bin"), std::string::npos) << r.err;
    // Usage errors.
    EXPECT_EQ(runCommand({ivmBinary(), "trace", ivm_, "--hits", out}).exit_code, 2);
    EXPECT_EQ(runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_}).exit_code, 2);
    EXPECT_EQ(runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", out, "--backend", "gpu"}).exit_code,
              2);
    EXPECT_EQ(runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", out, "--threads", "x"}).exit_code, 2);
    EXPECT_FALSE(fs::exists(out));
    // Nothing but the inputs and the earlier tests' outputs was left behind (no temporaries).
    for (const auto& entry : fs::directory_iterator(dir_))
        EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
}

TEST_F(TraceCommand, RefusesToOverwriteWithoutForce) {
    const std::string out = dir_ + "/existing.bin";
    writeFile(out, "keep", 4);
    auto r = runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", out});
    EXPECT_EQ(r.exit_code, 4);
    EXPECT_NE(r.err.find("ivm: error: " + out + ": exists"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
    EXPECT_EQ(readFile(out), "keep");
    r = runCommand({ivmBinary(), "trace", ivm_, "--rays", rays_path_, "--hits", out, "--force"});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(fs::file_size(out), rays_->size() * 16);
}

TEST_F(TraceCommand, HelpDocumentsTheRecords) {
    const auto r = runCommand({ivmBinary(), "trace", "--help"});
    EXPECT_EQ(r.exit_code, 0);
    for (const char* text : {"ox oy oz dx dy dz tmin tmax", "+inf for a miss", "0xFFFFFFFF", "--occlusion", "t = -inf",
                             "(default: 0)", "--backend", "invalid_rays", "non-finite"})
        EXPECT_NE(r.out.find(text), std::string::npos) << text;
}

}  // namespace
}  // namespace ivm
