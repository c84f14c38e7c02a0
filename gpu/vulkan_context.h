// A small Vulkan compute runtime: one device, one queue, storage buffers and compute kernels.
//
// The Vulkan loader (libvulkan.so.1) is opened at run time with dlopen, so `ivm` starts, and its CPU
// commands work, on machines without Vulkan; only a GPU command then fails, with GpuUnavailable.
// Device choice: a discrete GPU first, then integrated, virtual, and last a CPU implementation
// (Mesa's lavapipe, which the tests run on). IVM_VULKAN_DEVICE=N picks the N-th device the loader
// lists instead. The tracer's kernels need shaderFloat64 (see docs/gpu.md, "Frames"), so a device
// without it is not chosen.
#pragma once

#define VK_NO_PROTOTYPES
#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace ivm::gpu {

// No usable Vulkan here: no loader library, no driver, or no device with what the kernels need.
// `ivm` maps it to exit code 3 (kExitUnavailable).
class GpuUnavailable : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// A Vulkan call failed on a device that was usable (out of memory, device lost, ...).
class GpuError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct Functions;  // the entry points, loaded from the loader library (vulkan_context.cpp)

class Context;

// A storage buffer in device memory. Host-visible when the device has such device-local memory
// (lavapipe, integrated GPUs, resizable BAR); otherwise written and read through a staging buffer.
class Buffer {
public:
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;
    ~Buffer();

    VkBuffer handle() const { return buffer_; }
    size_t size() const { return size_; }
    void upload(const void* bytes, size_t size, size_t offset = 0);
    void download(void* bytes, size_t size, size_t offset = 0) const;

private:
    friend class Context;
    Buffer(const Context& context, size_t size);
    const Context& context_;
    VkBuffer buffer_ = VK_NULL_HANDLE;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    void* mapped_ = nullptr;  // null when the memory is not host-visible
    size_t size_ = 0;
};

// A compute pipeline: SPIR-V words, `bindings` storage buffers at set 0, bindings 0..n-1, and a push
// constant block of `push_bytes`.
class Kernel {
public:
    Kernel(const Kernel&) = delete;
    Kernel& operator=(const Kernel&) = delete;
    ~Kernel();

    // Runs groups_x work groups with `buffers` bound in order and `push` as the push constants, and
    // waits for it. Returns the kernel's device time in seconds (from timestamps), or a negative
    // value when the queue cannot time.
    double dispatch(const std::vector<const Buffer*>& buffers, const void* push, uint32_t groups_x) const;

private:
    friend class Context;
    Kernel(const Context& context, const uint32_t* spirv, size_t words, uint32_t bindings, uint32_t push_bytes);
    const Context& context_;
    uint32_t bindings_ = 0, push_bytes_ = 0;
    VkShaderModule module_ = VK_NULL_HANDLE;
    VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
    VkPipelineLayout layout_ = VK_NULL_HANDLE;
    VkPipeline pipeline_ = VK_NULL_HANDLE;
    VkDescriptorPool pool_ = VK_NULL_HANDLE;
    VkDescriptorSet set_ = VK_NULL_HANDLE;
};

struct DeviceInfo {
    std::string name;         // "llvmpipe (LLVM 15.0.6, 256 bits)", "NVIDIA H100 80GB HBM3"
    std::string type;         // "discrete", "integrated", "virtual", "cpu", "other"
    std::string api_version;  // "1.3.230"
    std::string driver_version;
    uint32_t max_groups_x = 0;               // maxComputeWorkGroupCount[0]
    uint64_t max_storage_buffer_range = 0;   // bytes one storage buffer binding may span
    bool float64 = false;
};

class Context {
public:
    // Opens the loader, makes an instance and a device; throws GpuUnavailable when there is none
    // that can run the kernels.
    Context();
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    const DeviceInfo& device() const { return info_; }

    std::unique_ptr<Buffer> createBuffer(size_t size) const;
    std::unique_ptr<Kernel> createKernel(const uint32_t* spirv, size_t words, uint32_t bindings,
                                         uint32_t push_bytes) const;

    // Implementation details shared with Buffer and Kernel.
    const Functions& vk() const { return *vk_; }
    VkDevice deviceHandle() const { return device_; }
    // Records commands with `record`, submits them and waits.
    template <typename F>
    void submit(F&& record) const;
    void submitRecorded(void (*record)(VkCommandBuffer, void*), void* user) const;
    uint32_t memoryType(uint32_t type_bits, VkMemoryPropertyFlags want) const;
    double timestampPeriodNs() const { return timestamp_period_ns_; }
    // IVM_VULKAN_STAGING=1: never write or read buffers in place, always through staging copies (the
    // path of a discrete GPU without host-visible device memory; the tests take it on lavapipe).
    bool forceStaging() const { return force_staging_; }
    bool canTime() const { return timestamp_valid_bits_ != 0; }

private:
    std::unique_ptr<Functions> vk_;
    void* library_ = nullptr;
    VkInstance instance_ = VK_NULL_HANDLE;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    uint32_t queue_family_ = 0;
    VkCommandPool command_pool_ = VK_NULL_HANDLE;
    VkPhysicalDeviceMemoryProperties memory_{};
    double timestamp_period_ns_ = 1;
    uint32_t timestamp_valid_bits_ = 0;
    bool force_staging_ = false;
    DeviceInfo info_;
};

template <typename F>
void Context::submit(F&& record) const {
    submitRecorded([](VkCommandBuffer cb, void* user) { (*static_cast<F*>(user))(cb); }, &record);
}

// Throws GpuError naming the call when `result` is not VK_SUCCESS.
void check(VkResult result, const char* what);

}  // namespace ivm::gpu
