// writer.cpp: the bytes are deterministic and valid, and files appear whole or not at all.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sys/stat.h>
#include <unistd.h>

#include "ivm.h"
#include "writer.h"

namespace fs = std::filesystem;

namespace {

// One cluster holding one triangle off the origin's plane, and one degenerate triangle.
ivm::PreparedMesh tinyMesh() {
    ivm::PreparedMesh m;
    m.frame.translation[0] = 10.0;
    m.positions = {1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1};
    m.indices = {0, 1, 2, 3, 3, 3};
    // M = identity columns, so M^-1 = I and q' = (1, 1, 1).
    m.records = {1, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 1, /* degenerate: */ 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    m.triangle_flags = {0, IVM_TRI_DEGENERATE | IVM_TRI_REPEATED_INDEX};
    m.source_triangles = {0, 1};
    m.source_vertices = {0, 1, 2, 3};
    ivm_cluster c{};
    c.triangle_count = 2;
    c.vertex_count = 4;
    for (int k = 0; k < 3; ++k) c.bounds_max[k] = 1.f;
    m.clusters = {c};
    return m;
}

fs::path scratchDir(const std::string& name) {
    fs::path p = fs::temp_directory_path() / ("ivm_writer_test_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

TEST(Writer, BytesParseValidateAndRepeat) {
    std::string error;
    const std::vector<uint8_t> a = ivm::serializeIvm(tinyMesh(), &error);
    ASSERT_FALSE(a.empty()) << error;
    EXPECT_EQ(a, ivm::serializeIvm(tinyMesh()));
    ivm_file f;
    ASSERT_EQ(ivm_parse(a.data(), a.size(), &f, nullptr), IVM_OK);
    EXPECT_EQ(ivm_validate(&f, IVM_CHECK_ALL, nullptr), IVM_OK);
    EXPECT_EQ(f.triangle_count, 2u);
    EXPECT_EQ(f.record_floats, 12u);
    EXPECT_EQ(f.frame->translation[0], 10.0);
    EXPECT_EQ(a.size() % 4, 0u);
}

TEST(Writer, RefusesInvalidMesh) {
    ivm::PreparedMesh m = tinyMesh();
    m.indices[0] = 7;  // outside the cluster's vertices
    std::string error;
    EXPECT_TRUE(ivm::serializeIvm(m, &error).empty());
    EXPECT_NE(error.find("IVM_ERROR_INDEX_OUT_OF_RANGE"), std::string::npos) << error;
}

TEST(Writer, AtomicWriteRefusesOverwriteWithoutForce) {
    const fs::path dir = scratchDir("overwrite");
    const std::string path = (dir / "a.ivm").string();
    const std::vector<uint8_t> bytes = ivm::serializeIvm(tinyMesh());
    std::string error;
    ASSERT_EQ(ivm::writeFileAtomic(path, bytes, false, &error), ivm::WriteStatus::kOk) << error;
    EXPECT_EQ(fs::file_size(path), bytes.size());
    EXPECT_EQ(ivm::writeFileAtomic(path, {1, 2, 3}, false, &error), ivm::WriteStatus::kExists);
    EXPECT_EQ(fs::file_size(path), bytes.size());
    EXPECT_EQ(ivm::writeFileAtomic(path, {1, 2, 3}, true, &error), ivm::WriteStatus::kOk);
    EXPECT_EQ(fs::file_size(path), 3u);
    // Nothing but the output is left in the directory: no temporaries.
    EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
    fs::remove_all(dir);
}

TEST(Writer, UnwritableDirectoryLeavesNothing) {
    if (::geteuid() == 0) {
        // root ignores directory permissions; a path under a regular file fails for everyone.
        const fs::path dir = scratchDir("unwritable");
        std::ofstream(dir / "file") << "x";
        std::string error;
        EXPECT_EQ(ivm::writeFileAtomic((dir / "file" / "a.ivm").string(), {1}, false, &error),
                  ivm::WriteStatus::kCannotWrite);
        EXPECT_FALSE(error.empty());
        EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
        fs::remove_all(dir);
        return;
    }
    const fs::path dir = scratchDir("readonly");
    ::chmod(dir.c_str(), 0555);
    std::string error;
    EXPECT_EQ(ivm::writeFileAtomic((dir / "a.ivm").string(), {1}, false, &error), ivm::WriteStatus::kCannotWrite);
    EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 0);
    ::chmod(dir.c_str(), 0755);
    fs::remove_all(dir);
}

}  // namespace
