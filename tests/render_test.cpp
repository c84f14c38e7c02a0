// Pictures: deterministic for any thread count, framed by the default camera, valid PNG; and the
// `ivm render` command's exit codes and outputs.
#include "render.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <png.h>

#include "support/run_command.h"
#include "support/tracer_meshes.h"
#include "writer.h"

namespace ivm {
namespace {

namespace fs = std::filesystem;
using test::BuildOptions;
using test::LoadedFile;

bool isBackground(const uint8_t* px) {
    return px[0] == kBackground[0] && px[1] == kBackground[1] && px[2] == kBackground[2];
}

LoadedFile sphereFile(const double translation[3] = nullptr) {
    const double c[3] = {0.3, -0.2, 0.1};
    BuildOptions opt;
    if (translation)
        for (int k = 0; k < 3; ++k) opt.translation[k] = translation[k];
    LoadedFile lf;
    EXPECT_TRUE(test::load(test::buildMesh(test::icosphere(4, c, 1.5), opt), &lf));
    return lf;
}

TEST(Render, SameBytesWithOneAndTwoThreads) {
    const LoadedFile lf = sphereFile();
    const Tracer tracer(lf.file);
    const Camera cam = defaultCamera(tracer, 200, 150);
    RenderSettings s1, s2;
    s1.width = s2.width = 200;
    s1.height = s2.height = 150;
    s1.threads = 1;
    s2.threads = 2;
    s2.tile_size = 7;  // a different split of the work, same picture
    RenderStats st1, st2;
    const Image a = render(tracer, cam, s1, &st1), b = render(tracer, cam, s2, &st2);
    EXPECT_EQ(a.rgb, b.rgb);
    EXPECT_EQ(st1.hits, st2.hits);
    std::vector<uint8_t> pa, pb;
    std::string err;
    ASSERT_TRUE(encodePng(a, &pa, &err)) << err;
    ASSERT_TRUE(encodePng(b, &pb, &err)) << err;
    EXPECT_EQ(pa, pb);
    std::printf("[ render ] 200x150: 1 thread %.1f krays/s, 2 threads %.1f krays/s, %llu hits\n",
                st1.rays / st1.seconds * 1e-3, st2.rays / st2.seconds * 1e-3,
                static_cast<unsigned long long>(st1.hits));
}

void expectFramed(const Tracer& tracer, uint32_t w, uint32_t h) {
    RenderSettings s;
    s.width = w;
    s.height = h;
    RenderStats st;
    const Image img = render(tracer, defaultCamera(tracer, w, h), s, &st);
    const uint8_t* centre = img.pixel(w / 2, h / 2);
    EXPECT_FALSE(isBackground(centre));
    EXPECT_GT(int(centre[0]) + centre[1] + centre[2], 3 * 100) << "the centre faces the headlight: brightly lit";
    // The whole mesh is in the picture: the border is background, and the mesh covers a fair part.
    for (uint32_t x = 0; x < w; ++x) {
        EXPECT_TRUE(isBackground(img.pixel(x, 0)));
        EXPECT_TRUE(isBackground(img.pixel(x, h - 1)));
    }
    for (uint32_t y = 0; y < h; ++y) {
        EXPECT_TRUE(isBackground(img.pixel(0, y)));
        EXPECT_TRUE(isBackground(img.pixel(w - 1, y)));
    }
    EXPECT_GT(st.hits, uint64_t(w) * h / 10);
}

TEST(Render, DefaultCameraFramesTheMesh) {
    const LoadedFile lf = sphereFile();
    const Tracer tracer(lf.file);
    expectFramed(tracer, 160, 120);
    expectFramed(tracer, 90, 200);  // portrait: the horizontal field of view is the tighter one
}

TEST(Render, DefaultCameraFramesAFarMesh) {
    const double far[3] = {250000.5, 125000.25, -900000.0};
    const LoadedFile lf = sphereFile(far);
    const Tracer tracer(lf.file);
    double lo[3], hi[3];
    ASSERT_TRUE(tracer.worldBounds(lo, hi));
    for (int k = 0; k < 3; ++k) {
        EXPECT_LT(lo[k], far[k]);
        EXPECT_GT(hi[k], far[k]);
    }
    expectFramed(tracer, 120, 90);
}

TEST(Render, NormalShadingShowsTheNormal) {
    const LoadedFile lf = sphereFile();
    const Tracer tracer(lf.file);
    const Camera cam = defaultCamera(tracer, 64, 48);
    RenderSettings s;
    s.width = 64;
    s.height = 48;
    s.shading = Shading::kNormals;
    const Image img = render(tracer, cam, s);
    const Hit h = tracer.intersect(primaryRay(cam, 64, 48, 32, 24));
    ASSERT_TRUE(h.valid());
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(img.pixel(32, 24)[k], 127.5 * (h.normal[k] + 1), 0.51);
    EXPECT_TRUE(isBackground(img.pixel(0, 0)));
}

TEST(Render, EmptyMeshRendersBackground) {
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh({}, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    RenderSettings s;
    s.width = 8;
    s.height = 8;
    const Camera cam = defaultCamera(tracer, 8, 8);
    std::string why;
    EXPECT_TRUE(validCamera(cam, &why)) << why;
    const Image img = render(tracer, cam, s);
    for (uint32_t y = 0; y < 8; ++y)
        for (uint32_t x = 0; x < 8; ++x) EXPECT_TRUE(isBackground(img.pixel(x, y)));
}

TEST(Render, PrimaryRayOfTheCentrePixelLooksAtTheTarget) {
    Camera cam;
    cam.eye[0] = 1;
    cam.eye[1] = 2;
    cam.eye[2] = 3;
    cam.target[0] = -1;
    const Ray r = primaryRay(cam, 101, 51, 50, 25);
    double f[3], l = 0;
    for (int k = 0; k < 3; ++k) {
        f[k] = cam.target[k] - cam.eye[k];
        l += f[k] * f[k];
    }
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(r.dir[k], f[k] / std::sqrt(l), 1e-12);
    // Top-left pixel looks up and left.
    const Ray tl = primaryRay(cam, 101, 51, 0, 0);
    EXPECT_GT(tl.dir[1], r.dir[1]);
}

TEST(Render, RejectsBadCameras) {
    Camera c;
    std::string why;
    EXPECT_TRUE(validCamera(c, &why));
    Camera same = c;
    std::memcpy(same.target, same.eye, sizeof same.eye);
    EXPECT_FALSE(validCamera(same, &why));
    Camera parallel = c;
    parallel.up[1] = 0;
    parallel.up[2] = 1;
    EXPECT_FALSE(validCamera(parallel, &why));
    Camera fov = c;
    fov.fov_deg = 180;
    EXPECT_FALSE(validCamera(fov, &why));
}

TEST(Render, PngRoundTrips) {
    Image img;
    img.width = 5;
    img.height = 3;
    for (uint32_t i = 0; i < 15 * 3; ++i) img.rgb.push_back(static_cast<uint8_t>(i * 17));
    std::vector<uint8_t> png;
    std::string err;
    ASSERT_TRUE(encodePng(img, &png, &err)) << err;
    png_image decoded;
    std::memset(&decoded, 0, sizeof decoded);
    decoded.version = PNG_IMAGE_VERSION;
    ASSERT_TRUE(png_image_begin_read_from_memory(&decoded, png.data(), png.size()));
    EXPECT_EQ(decoded.width, 5u);
    EXPECT_EQ(decoded.height, 3u);
    decoded.format = PNG_FORMAT_RGB;
    std::vector<uint8_t> pixels(PNG_IMAGE_SIZE(decoded));
    ASSERT_TRUE(png_image_finish_read(&decoded, nullptr, pixels.data(), 0, nullptr));
    EXPECT_EQ(pixels, img.rgb);
    Image empty;
    EXPECT_FALSE(encodePng(empty, &png, &err));
}

// ---- the command ---------------------------------------------------------------------------

std::vector<uint8_t> readBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}
void writeBytes(const std::string& path, const std::vector<uint8_t>& b) {
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), b.size());
}

class RenderCommand : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = test::scratchDirectory("render");
        ivm_ = dir_ + "/sphere.ivm";
        const LoadedFile lf = sphereFile();
        writeBytes(ivm_, lf.bytes);
    }
    void TearDown() override { fs::remove_all(dir_); }
    std::string dir_, ivm_;
};

TEST_F(RenderCommand, WritesAPngAndRefusesToOverwrite) {
    const std::string out = dir_ + "/out.png";
    auto r = test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--width", "64", "--height", "48", "--stats"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::vector<uint8_t> first = readBytes(out);
    ASSERT_GT(first.size(), 8u);
    EXPECT_EQ(std::memcmp(first.data(), "\x89PNG\r\n\x1a\n", 8), 0);
    EXPECT_NE(r.err.find("Mrays/s"), std::string::npos) << r.err;

    r = test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--width", "32", "--height", "32"});
    EXPECT_EQ(r.exit_code, 4);
    EXPECT_NE(r.err.find("ivm: error: " + out + ":"), std::string::npos) << r.err;
    EXPECT_EQ(readBytes(out), first);

    r = test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--width", "32", "--height", "32", "--force",
                          "--threads", "1"});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(readBytes(out), first);
    for (const auto& e : fs::directory_iterator(dir_))
        EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << "left a temporary: " << e.path();
}

TEST_F(RenderCommand, UnwritableOutputExitsFour) {
    const std::string out = dir_ + "/no-such-dir/out.png";
    const auto r = test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--width", "8", "--height", "8"});
    EXPECT_EQ(r.exit_code, 4);
    EXPECT_NE(r.err.find("ivm: error: " + out + ": cannot create output"), std::string::npos) << r.err;
}

TEST_F(RenderCommand, SameBytesForAnyThreadCount) {
    const std::string a = dir_ + "/a.png", b = dir_ + "/b.png";
    ASSERT_EQ(test::runCommand({test::ivmBinary(), "render", ivm_, "-o", a, "--width", "80", "--height", "60",
                                "--threads", "1"}).exit_code, 0);
    ASSERT_EQ(test::runCommand({test::ivmBinary(), "render", ivm_, "-o", b, "--width", "80", "--height", "60",
                                "--threads", "2"}).exit_code, 0);
    EXPECT_EQ(readBytes(a), readBytes(b));
}

TEST_F(RenderCommand, RefusesAnInvalidFile) {
    std::vector<uint8_t> bytes = readBytes(ivm_);
    bytes[bytes.size() - 5] ^= 0x40;  // inside the last payload: the structure parses, a checksum fails
    const std::string bad = dir_ + "/bad.ivm", out = dir_ + "/bad.png";
    writeBytes(bad, bytes);
    auto r = test::runCommand({test::ivmBinary(), "render", bad, "-o", out});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("ivm: error: " + bad + ": "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("IVM_ERROR_"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out));

    r = test::runCommand({test::ivmBinary(), "render", dir_ + "/missing.ivm", "-o", out});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_FALSE(fs::exists(out));
}

TEST_F(RenderCommand, UsageErrorsExitTwo) {
    const std::string out = dir_ + "/u.png";
    EXPECT_EQ(test::runCommand({test::ivmBinary(), "render", ivm_}).exit_code, 2);  // no -o
    auto r = test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--eye", "1,2"});
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_NE(r.err.find("--eye"), std::string::npos) << r.err;
    EXPECT_EQ(test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--fov", "0"}).exit_code, 2);
    EXPECT_EQ(test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--width", "0"}).exit_code, 2);
    EXPECT_EQ(test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--shade", "phong"}).exit_code, 2);
    EXPECT_EQ(test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--eye", "0,0,0", "--target", "0,0,0"})
                  .exit_code, 2);
    EXPECT_FALSE(fs::exists(out));
}

TEST_F(RenderCommand, HelpStatesDefaults) {
    const auto r = test::runCommand({test::ivmBinary(), "help", "render"});
    EXPECT_EQ(r.exit_code, 0);
    for (const char* s : {"default: 800", "default: 600", "default: 45", "default: 0,1,0", "--eye", "--target",
                          "--force", "default: headlight"})
        EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
}

TEST_F(RenderCommand, ExplicitCameraIsUsed) {
    // Looking away from the mesh: nothing but background.
    const std::string out = dir_ + "/away.png";
    auto r = test::runCommand({test::ivmBinary(), "render", ivm_, "-o", out, "--width", "16", "--height", "16",
                               "--eye", "0,0,10", "--target", "0,0,20"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::vector<uint8_t> bytes = readBytes(out);
    png_image decoded;
    std::memset(&decoded, 0, sizeof decoded);
    decoded.version = PNG_IMAGE_VERSION;
    ASSERT_TRUE(png_image_begin_read_from_memory(&decoded, bytes.data(), bytes.size()));
    decoded.format = PNG_FORMAT_RGB;
    std::vector<uint8_t> pixels(PNG_IMAGE_SIZE(decoded));
    ASSERT_TRUE(png_image_finish_read(&decoded, nullptr, pixels.data(), 0, nullptr));
    for (size_t i = 0; i < pixels.size(); i += 3) ASSERT_TRUE(isBackground(&pixels[i]));
}

}  // namespace
}  // namespace ivm
