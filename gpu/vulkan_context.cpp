#include "vulkan_context.h"

#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

namespace ivm::gpu {

// Every entry point the runtime uses, loaded by name (VK_NO_PROTOTYPES: nothing links libvulkan).
#define IVM_VK_INSTANCE_FUNCTIONS(X)            \
    X(vkDestroyInstance)                        \
    X(vkEnumeratePhysicalDevices)               \
    X(vkGetPhysicalDeviceProperties)            \
    X(vkGetPhysicalDeviceFeatures)              \
    X(vkGetPhysicalDeviceQueueFamilyProperties) \
    X(vkGetPhysicalDeviceMemoryProperties)      \
    X(vkCreateDevice)                           \
    X(vkGetDeviceProcAddr)
#define IVM_VK_DEVICE_FUNCTIONS(X) \
    X(vkDestroyDevice)             \
    X(vkGetDeviceQueue)            \
    X(vkCreateBuffer)              \
    X(vkDestroyBuffer)             \
    X(vkGetBufferMemoryRequirements) \
    X(vkAllocateMemory)            \
    X(vkFreeMemory)                \
    X(vkBindBufferMemory)          \
    X(vkMapMemory)                 \
    X(vkUnmapMemory)               \
    X(vkCreateShaderModule)        \
    X(vkDestroyShaderModule)       \
    X(vkCreateDescriptorSetLayout) \
    X(vkDestroyDescriptorSetLayout) \
    X(vkCreatePipelineLayout)      \
    X(vkDestroyPipelineLayout)     \
    X(vkCreateComputePipelines)    \
    X(vkDestroyPipeline)           \
    X(vkCreateDescriptorPool)      \
    X(vkDestroyDescriptorPool)     \
    X(vkAllocateDescriptorSets)    \
    X(vkUpdateDescriptorSets)      \
    X(vkCreateCommandPool)         \
    X(vkDestroyCommandPool)        \
    X(vkAllocateCommandBuffers)    \
    X(vkFreeCommandBuffers)        \
    X(vkBeginCommandBuffer)        \
    X(vkEndCommandBuffer)          \
    X(vkCmdBindPipeline)           \
    X(vkCmdBindDescriptorSets)     \
    X(vkCmdPushConstants)          \
    X(vkCmdDispatch)               \
    X(vkCmdCopyBuffer)             \
    X(vkCmdPipelineBarrier)        \
    X(vkCmdWriteTimestamp)         \
    X(vkCmdResetQueryPool)         \
    X(vkCreateQueryPool)           \
    X(vkDestroyQueryPool)          \
    X(vkGetQueryPoolResults)       \
    X(vkQueueSubmit)               \
    X(vkCreateFence)               \
    X(vkDestroyFence)              \
    X(vkWaitForFences)

struct Functions {
    PFN_vkGetInstanceProcAddr vkGetInstanceProcAddr = nullptr;
    PFN_vkCreateInstance vkCreateInstance = nullptr;
#define IVM_X(name) PFN_##name name = nullptr;
    IVM_VK_INSTANCE_FUNCTIONS(IVM_X)
    IVM_VK_DEVICE_FUNCTIONS(IVM_X)
#undef IVM_X
};

namespace {

const char* resultName(VkResult r) {
    switch (r) {
        case VK_SUCCESS: return "VK_SUCCESS";
        case VK_NOT_READY: return "VK_NOT_READY";
        case VK_TIMEOUT: return "VK_TIMEOUT";
        case VK_INCOMPLETE: return "VK_INCOMPLETE";
        case VK_ERROR_OUT_OF_HOST_MEMORY: return "VK_ERROR_OUT_OF_HOST_MEMORY";
        case VK_ERROR_OUT_OF_DEVICE_MEMORY: return "VK_ERROR_OUT_OF_DEVICE_MEMORY";
        case VK_ERROR_INITIALIZATION_FAILED: return "VK_ERROR_INITIALIZATION_FAILED";
        case VK_ERROR_DEVICE_LOST: return "VK_ERROR_DEVICE_LOST";
        case VK_ERROR_MEMORY_MAP_FAILED: return "VK_ERROR_MEMORY_MAP_FAILED";
        case VK_ERROR_LAYER_NOT_PRESENT: return "VK_ERROR_LAYER_NOT_PRESENT";
        case VK_ERROR_EXTENSION_NOT_PRESENT: return "VK_ERROR_EXTENSION_NOT_PRESENT";
        case VK_ERROR_FEATURE_NOT_PRESENT: return "VK_ERROR_FEATURE_NOT_PRESENT";
        case VK_ERROR_INCOMPATIBLE_DRIVER: return "VK_ERROR_INCOMPATIBLE_DRIVER";
        case VK_ERROR_TOO_MANY_OBJECTS: return "VK_ERROR_TOO_MANY_OBJECTS";
        default: return "VkResult";
    }
}

std::string versionString(uint32_t v) {
    return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) + "." +
           std::to_string(VK_API_VERSION_PATCH(v));
}

const char* typeName(VkPhysicalDeviceType t) {
    switch (t) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete";
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated";
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual";
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
        default: return "other";
    }
}

// Lower is preferred.
int typeRank(VkPhysicalDeviceType t) {
    switch (t) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
        default: return 4;
    }
}

}  // namespace

void check(VkResult result, const char* what) {
    if (result != VK_SUCCESS)
        throw GpuError(std::string(what) + " failed: " + resultName(result) + " (" + std::to_string(result) + ")");
}

Context::Context() : vk_(std::make_unique<Functions>()) {
    library_ = dlopen("libvulkan.so.1", RTLD_NOW | RTLD_LOCAL);
    if (!library_)
        throw GpuUnavailable("no Vulkan loader (libvulkan.so.1 cannot be opened; install libvulkan1 and a driver, "
                             "e.g. mesa-vulkan-drivers)");
    Functions& f = *vk_;
    f.vkGetInstanceProcAddr = reinterpret_cast<PFN_vkGetInstanceProcAddr>(dlsym(library_, "vkGetInstanceProcAddr"));
    if (!f.vkGetInstanceProcAddr) throw GpuUnavailable("the Vulkan loader has no vkGetInstanceProcAddr");
    f.vkCreateInstance = reinterpret_cast<PFN_vkCreateInstance>(f.vkGetInstanceProcAddr(nullptr, "vkCreateInstance"));

    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "ivm";
    app.apiVersion = VK_API_VERSION_1_1;
    VkInstanceCreateInfo ici{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    ici.pApplicationInfo = &app;
    const VkResult created = f.vkCreateInstance(&ici, nullptr, &instance_);
    if (created == VK_ERROR_INCOMPATIBLE_DRIVER || created == VK_ERROR_INITIALIZATION_FAILED)
        throw GpuUnavailable(std::string("no Vulkan driver (vkCreateInstance: ") + resultName(created) + ")");
    check(created, "vkCreateInstance");
#define IVM_X(name)                                                                                   \
    f.name = reinterpret_cast<PFN_##name>(f.vkGetInstanceProcAddr(instance_, #name));               \
    if (!f.name) throw GpuUnavailable("the Vulkan loader has no " #name);
    IVM_VK_INSTANCE_FUNCTIONS(IVM_X)
#undef IVM_X

    uint32_t count = 0;
    VkResult listed = f.vkEnumeratePhysicalDevices(instance_, &count, nullptr);
    if (listed == VK_ERROR_INITIALIZATION_FAILED || count == 0)
        throw GpuUnavailable("no Vulkan device (the loader found no driver with a device; set VK_ICD_FILENAMES or "
                             "install mesa-vulkan-drivers for lavapipe)");
    check(listed, "vkEnumeratePhysicalDevices");
    std::vector<VkPhysicalDevice> devices(count);
    check(f.vkEnumeratePhysicalDevices(instance_, &count, devices.data()), "vkEnumeratePhysicalDevices");
    devices.resize(count);

    // Candidates: a compute queue and shaderFloat64.
    struct Candidate {
        VkPhysicalDevice device;
        uint32_t index, queue_family;
        VkPhysicalDeviceProperties props;
    };
    std::vector<Candidate> usable;
    std::string rejected;
    for (uint32_t i = 0; i < devices.size(); ++i) {
        VkPhysicalDeviceProperties props;
        VkPhysicalDeviceFeatures features;
        f.vkGetPhysicalDeviceProperties(devices[i], &props);
        f.vkGetPhysicalDeviceFeatures(devices[i], &features);
        uint32_t nq = 0;
        f.vkGetPhysicalDeviceQueueFamilyProperties(devices[i], &nq, nullptr);
        std::vector<VkQueueFamilyProperties> families(nq);
        f.vkGetPhysicalDeviceQueueFamilyProperties(devices[i], &nq, families.data());
        uint32_t family = UINT32_MAX;
        for (uint32_t q = 0; q < nq && family == UINT32_MAX; ++q)
            if (families[q].queueFlags & VK_QUEUE_COMPUTE_BIT) family = q;
        const char* why = family == UINT32_MAX ? "no compute queue" : !features.shaderFloat64 ? "no shaderFloat64" : nullptr;
        if (why) {
            rejected += std::string(rejected.empty() ? "" : "; ") + props.deviceName + ": " + why;
            continue;
        }
        usable.push_back({devices[i], i, family, props});
    }
    const char* pick = std::getenv("IVM_VULKAN_DEVICE");
    const Candidate* chosen = nullptr;
    if (pick && *pick) {
        char* end = nullptr;
        const unsigned long want = std::strtoul(pick, &end, 10);
        for (const Candidate& c : usable)
            if (*end == '\0' && c.index == want) chosen = &c;
        if (!chosen)
            throw GpuUnavailable("IVM_VULKAN_DEVICE=" + std::string(pick) + " names no usable device (" +
                                 std::to_string(devices.size()) + " listed" + (rejected.empty() ? "" : "; " + rejected) + ")");
    } else {
        for (const Candidate& c : usable)
            if (!chosen || typeRank(c.props.deviceType) < typeRank(chosen->props.deviceType)) chosen = &c;
    }
    if (!chosen) throw GpuUnavailable("no usable Vulkan device (" + rejected + ")");
    physical_ = chosen->device;
    queue_family_ = chosen->queue_family;

    const float priority = 1.0f;
    VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qci.queueFamilyIndex = queue_family_;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    VkPhysicalDeviceFeatures enabled{};
    enabled.shaderFloat64 = VK_TRUE;
    VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    dci.pEnabledFeatures = &enabled;
    check(f.vkCreateDevice(physical_, &dci, nullptr, &device_), "vkCreateDevice");
#define IVM_X(name)                                                                      \
    f.name = reinterpret_cast<PFN_##name>(f.vkGetDeviceProcAddr(device_, #name));       \
    if (!f.name) throw GpuUnavailable("the Vulkan device has no " #name);
    IVM_VK_DEVICE_FUNCTIONS(IVM_X)
#undef IVM_X
    f.vkGetDeviceQueue(device_, queue_family_, 0, &queue_);
    f.vkGetPhysicalDeviceMemoryProperties(physical_, &memory_);

    VkCommandPoolCreateInfo pci{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pci.queueFamilyIndex = queue_family_;
    pci.flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT;
    check(f.vkCreateCommandPool(device_, &pci, nullptr, &command_pool_), "vkCreateCommandPool");

    uint32_t nq = 0;
    f.vkGetPhysicalDeviceQueueFamilyProperties(physical_, &nq, nullptr);
    std::vector<VkQueueFamilyProperties> families(nq);
    f.vkGetPhysicalDeviceQueueFamilyProperties(physical_, &nq, families.data());
    timestamp_valid_bits_ = families[queue_family_].timestampValidBits;
    timestamp_period_ns_ = chosen->props.limits.timestampPeriod;

    info_.name = chosen->props.deviceName;
    info_.type = typeName(chosen->props.deviceType);
    info_.api_version = versionString(chosen->props.apiVersion);
    info_.driver_version = std::to_string(chosen->props.driverVersion);
    info_.max_groups_x = chosen->props.limits.maxComputeWorkGroupCount[0];
    info_.max_storage_buffer_range = chosen->props.limits.maxStorageBufferRange;
    info_.float64 = true;
    const char* staging = std::getenv("IVM_VULKAN_STAGING");
    force_staging_ = staging && *staging && std::string(staging) != "0";
}

Context::~Context() {
    if (vk_ && device_) {
        vk_->vkDestroyCommandPool(device_, command_pool_, nullptr);
        vk_->vkDestroyDevice(device_, nullptr);
    }
    if (vk_ && instance_ && vk_->vkDestroyInstance) vk_->vkDestroyInstance(instance_, nullptr);
    if (library_) dlclose(library_);
}

uint32_t Context::memoryType(uint32_t type_bits, VkMemoryPropertyFlags want) const {
    for (uint32_t i = 0; i < memory_.memoryTypeCount; ++i)
        if ((type_bits & (1u << i)) && (memory_.memoryTypes[i].propertyFlags & want) == want) return i;
    return UINT32_MAX;
}

void Context::submitRecorded(void (*record)(VkCommandBuffer, void*), void* user) const {
    const Functions& f = *vk_;
    VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    ai.commandPool = command_pool_;
    ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    ai.commandBufferCount = 1;
    VkCommandBuffer cb;
    check(f.vkAllocateCommandBuffers(device_, &ai, &cb), "vkAllocateCommandBuffers");
    VkFence fence = VK_NULL_HANDLE;
    try {
        VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
        bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
        check(f.vkBeginCommandBuffer(cb, &bi), "vkBeginCommandBuffer");
        record(cb, user);
        check(f.vkEndCommandBuffer(cb), "vkEndCommandBuffer");
        VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
        check(f.vkCreateFence(device_, &fci, nullptr, &fence), "vkCreateFence");
        VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
        si.commandBufferCount = 1;
        si.pCommandBuffers = &cb;
        check(f.vkQueueSubmit(queue_, 1, &si, fence), "vkQueueSubmit");
        check(f.vkWaitForFences(device_, 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    } catch (...) {
        if (fence) f.vkDestroyFence(device_, fence, nullptr);
        f.vkFreeCommandBuffers(device_, command_pool_, 1, &cb);
        throw;
    }
    f.vkDestroyFence(device_, fence, nullptr);
    f.vkFreeCommandBuffers(device_, command_pool_, 1, &cb);
}

std::unique_ptr<Buffer> Context::createBuffer(size_t size) const {
    return std::unique_ptr<Buffer>(new Buffer(*this, size));
}

std::unique_ptr<Kernel> Context::createKernel(const uint32_t* spirv, size_t words, uint32_t bindings,
                                              uint32_t push_bytes) const {
    return std::unique_ptr<Kernel>(new Kernel(*this, spirv, words, bindings, push_bytes));
}

// ---- buffers ------------------------------------------------------------------------------------

namespace {

struct RawBuffer {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    bool host_visible = false;
};

// A buffer of `size` bytes (at least 4: Vulkan has no empty buffers). `prefer` first, else `fallback`.
RawBuffer makeBuffer(const Context& c, size_t size, VkBufferUsageFlags usage, VkMemoryPropertyFlags prefer,
                     VkMemoryPropertyFlags fallback) {
    const Functions& f = c.vk();
    RawBuffer r;
    VkBufferCreateInfo bci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bci.size = std::max<size_t>(size, 4);
    bci.usage = usage;
    bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(f.vkCreateBuffer(c.deviceHandle(), &bci, nullptr, &r.buffer), "vkCreateBuffer");
    VkMemoryRequirements req;
    f.vkGetBufferMemoryRequirements(c.deviceHandle(), r.buffer, &req);
    // The preferred kind first; when it has no type or its heap is full (the 256 MiB host-visible
    // window of a discrete GPU without resizable BAR fills quickly), the fallback.
    VkMemoryPropertyFlags got = 0;
    VkResult allocated = VK_ERROR_OUT_OF_DEVICE_MEMORY;
    for (VkMemoryPropertyFlags want : {prefer, fallback}) {
        const uint32_t type = c.memoryType(req.memoryTypeBits, want);
        if (type == UINT32_MAX) continue;
        VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        mai.allocationSize = req.size;
        mai.memoryTypeIndex = type;
        allocated = f.vkAllocateMemory(c.deviceHandle(), &mai, nullptr, &r.memory);
        if (allocated == VK_SUCCESS) {
            got = want;
            break;
        }
    }
    if (allocated != VK_SUCCESS) {
        f.vkDestroyBuffer(c.deviceHandle(), r.buffer, nullptr);
        check(allocated, ("vkAllocateMemory (" + std::to_string(size) + " bytes)").c_str());
    }
    check(f.vkBindBufferMemory(c.deviceHandle(), r.buffer, r.memory, 0), "vkBindBufferMemory");
    r.host_visible = (got & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) != 0;
    return r;
}

void freeBuffer(const Context& c, RawBuffer& r) {
    c.vk().vkDestroyBuffer(c.deviceHandle(), r.buffer, nullptr);
    c.vk().vkFreeMemory(c.deviceHandle(), r.memory, nullptr);
    r = RawBuffer();
}

constexpr VkMemoryPropertyFlags kHostCoherent = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;

// Copies through a host-visible staging buffer: to_device true uploads, false downloads.
void staged(const Context& c, VkBuffer device_buffer, void* bytes, size_t size, size_t offset, bool to_device) {
    RawBuffer staging = makeBuffer(c, size, VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                                   kHostCoherent | VK_MEMORY_PROPERTY_HOST_CACHED_BIT, kHostCoherent);
    try {
        void* p = nullptr;
        check(c.vk().vkMapMemory(c.deviceHandle(), staging.memory, 0, VK_WHOLE_SIZE, 0, &p), "vkMapMemory");
        if (to_device) std::memcpy(p, bytes, size);
        c.submit([&](VkCommandBuffer cb) {
            VkBufferCopy region{to_device ? 0 : offset, to_device ? offset : 0, size};
            if (to_device) {
                c.vk().vkCmdCopyBuffer(cb, staging.buffer, device_buffer, 1, &region);
            } else {
                c.vk().vkCmdCopyBuffer(cb, device_buffer, staging.buffer, 1, &region);
                // The copy's writes become visible to the host's reads after the fence.
                VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
                mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
                mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
                c.vk().vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0,
                                            nullptr, 0, nullptr);
            }
        });
        if (!to_device) std::memcpy(bytes, p, size);
        c.vk().vkUnmapMemory(c.deviceHandle(), staging.memory);
    } catch (...) {
        freeBuffer(c, staging);
        throw;
    }
    freeBuffer(c, staging);
}

}  // namespace

Buffer::Buffer(const Context& context, size_t size) : context_(context), size_(size) {
    // Device-local first; host-visible device-local memory (lavapipe, integrated, resizable BAR) is
    // written in place, anything else through staging copies.
    RawBuffer r = makeBuffer(context, size,
                             VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT |
                                 VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                             VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | kHostCoherent, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    buffer_ = r.buffer;
    memory_ = r.memory;
    if (r.host_visible && !context.forceStaging()) check(context.vk().vkMapMemory(context.deviceHandle(), memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
}

Buffer::~Buffer() {
    if (mapped_) context_.vk().vkUnmapMemory(context_.deviceHandle(), memory_);
    context_.vk().vkDestroyBuffer(context_.deviceHandle(), buffer_, nullptr);
    context_.vk().vkFreeMemory(context_.deviceHandle(), memory_, nullptr);
}

void Buffer::upload(const void* bytes, size_t size, size_t offset) {
    if (offset > size_ || size > size_ - offset) throw GpuError("upload outside a buffer");
    if (!size) return;
    if (mapped_)
        std::memcpy(static_cast<uint8_t*>(mapped_) + offset, bytes, size);
    else
        staged(context_, buffer_, const_cast<void*>(bytes), size, offset, true);
}

void Buffer::download(void* bytes, size_t size, size_t offset) const {
    if (offset > size_ || size > size_ - offset) throw GpuError("download outside a buffer");
    if (!size) return;
    if (mapped_)
        std::memcpy(bytes, static_cast<const uint8_t*>(mapped_) + offset, size);
    else
        staged(context_, buffer_, bytes, size, offset, false);
}

// ---- kernels ------------------------------------------------------------------------------------

Kernel::Kernel(const Context& context, const uint32_t* spirv, size_t words, uint32_t bindings, uint32_t push_bytes)
    : context_(context), bindings_(bindings), push_bytes_(push_bytes) {
    const Functions& f = context.vk();
    const VkDevice dev = context.deviceHandle();
    VkShaderModuleCreateInfo smci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    smci.codeSize = words * 4;
    smci.pCode = spirv;
    check(f.vkCreateShaderModule(dev, &smci, nullptr, &module_), "vkCreateShaderModule");

    std::vector<VkDescriptorSetLayoutBinding> b(bindings);
    for (uint32_t i = 0; i < bindings; ++i) {
        b[i] = {};
        b[i].binding = i;
        b[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        b[i].descriptorCount = 1;
        b[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    }
    VkDescriptorSetLayoutCreateInfo dslci{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    dslci.bindingCount = bindings;
    dslci.pBindings = b.data();
    check(f.vkCreateDescriptorSetLayout(dev, &dslci, nullptr, &set_layout_), "vkCreateDescriptorSetLayout");

    VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes};
    VkPipelineLayoutCreateInfo plci{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    plci.setLayoutCount = 1;
    plci.pSetLayouts = &set_layout_;
    plci.pushConstantRangeCount = push_bytes ? 1 : 0;
    plci.pPushConstantRanges = &range;
    check(f.vkCreatePipelineLayout(dev, &plci, nullptr, &layout_), "vkCreatePipelineLayout");

    VkComputePipelineCreateInfo cpci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    cpci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    cpci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    cpci.stage.module = module_;
    cpci.stage.pName = "main";
    cpci.layout = layout_;
    check(f.vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &cpci, nullptr, &pipeline_), "vkCreateComputePipelines");

    VkDescriptorPoolSize ps{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, bindings};
    VkDescriptorPoolCreateInfo dpci{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpci.maxSets = 1;
    dpci.poolSizeCount = 1;
    dpci.pPoolSizes = &ps;
    check(f.vkCreateDescriptorPool(dev, &dpci, nullptr, &pool_), "vkCreateDescriptorPool");
    VkDescriptorSetAllocateInfo dsai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dsai.descriptorPool = pool_;
    dsai.descriptorSetCount = 1;
    dsai.pSetLayouts = &set_layout_;
    check(f.vkAllocateDescriptorSets(dev, &dsai, &set_), "vkAllocateDescriptorSets");
}

Kernel::~Kernel() {
    const Functions& f = context_.vk();
    const VkDevice dev = context_.deviceHandle();
    f.vkDestroyDescriptorPool(dev, pool_, nullptr);
    f.vkDestroyPipeline(dev, pipeline_, nullptr);
    f.vkDestroyPipelineLayout(dev, layout_, nullptr);
    f.vkDestroyDescriptorSetLayout(dev, set_layout_, nullptr);
    f.vkDestroyShaderModule(dev, module_, nullptr);
}

double Kernel::dispatch(const std::vector<const Buffer*>& buffers, const void* push, uint32_t groups_x) const {
    const Functions& f = context_.vk();
    const VkDevice dev = context_.deviceHandle();
    if (buffers.size() != bindings_) throw GpuError("kernel dispatched with the wrong number of buffers");
    std::vector<VkDescriptorBufferInfo> infos(bindings_);
    std::vector<VkWriteDescriptorSet> writes(bindings_);
    for (uint32_t i = 0; i < bindings_; ++i) {
        infos[i] = {buffers[i]->handle(), 0, VK_WHOLE_SIZE};
        writes[i] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        writes[i].dstSet = set_;
        writes[i].dstBinding = i;
        writes[i].descriptorCount = 1;
        writes[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        writes[i].pBufferInfo = &infos[i];
    }
    f.vkUpdateDescriptorSets(dev, bindings_, writes.data(), 0, nullptr);

    VkQueryPool queries = VK_NULL_HANDLE;
    if (context_.canTime()) {
        VkQueryPoolCreateInfo qpci{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
        qpci.queryType = VK_QUERY_TYPE_TIMESTAMP;
        qpci.queryCount = 2;
        check(f.vkCreateQueryPool(dev, &qpci, nullptr, &queries), "vkCreateQueryPool");
    }
    try {
        context_.submit([&](VkCommandBuffer cb) {
            // Earlier uploads (staging copies or host writes, in earlier submissions) become visible
            // to the kernel: a barrier's first scope is everything earlier in the queue's order.
            VkMemoryBarrier before{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
            before.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_HOST_WRITE_BIT;
            before.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
            f.vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_HOST_BIT,
                                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &before, 0, nullptr, 0, nullptr);
            if (queries) {
                f.vkCmdResetQueryPool(cb, queries, 0, 2);
                f.vkCmdWriteTimestamp(cb, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queries, 0);
            }
            f.vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_);
            f.vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, layout_, 0, 1, &set_, 0, nullptr);
            if (push_bytes_) f.vkCmdPushConstants(cb, layout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes_, push);
            f.vkCmdDispatch(cb, groups_x, 1, 1);
            if (queries) f.vkCmdWriteTimestamp(cb, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries, 1);
            // The kernel's writes become visible to later copies and host reads.
            VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
            mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
            mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
            f.vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                                   VK_PIPELINE_STAGE_HOST_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &mb, 0, nullptr,
                                   0, nullptr);
        });
    } catch (...) {
        if (queries) f.vkDestroyQueryPool(dev, queries, nullptr);
        throw;
    }
    double seconds = -1;
    if (queries) {
        uint64_t stamps[2] = {0, 0};
        if (f.vkGetQueryPoolResults(dev, queries, 0, 2, sizeof stamps, stamps, sizeof(uint64_t),
                                    VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT) == VK_SUCCESS)
            seconds = double(stamps[1] - stamps[0]) * context_.timestampPeriodNs() * 1e-9;
        f.vkDestroyQueryPool(dev, queries, nullptr);
    }
    return seconds;
}

}  // namespace ivm::gpu
