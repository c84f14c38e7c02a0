# ivm_core: importers, the converter's stages and the writer (everything but the command line).
# ivm_tracer: the reference CPU tracer over a parsed file.
# ivm: the command, one cmd_*.cpp per subcommand.
find_package(OpenMesh REQUIRED)
find_package(CGAL REQUIRED)
find_package(TBB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)
find_package(draco REQUIRED)

file(GLOB IVM_CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/import/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/stages/*.cpp)
list(FILTER IVM_CORE_SOURCES EXCLUDE REGEX "/(main|cmd_[a-z_]+)\\.cpp$")
add_library(ivm_core STATIC ${IVM_CORE_SOURCES})
target_include_directories(ivm_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ivm_core PUBLIC ivm::loader nlohmann_json::nlohmann_json TBB::tbb Threads::Threads
  PRIVATE OpenMeshCore CGAL::CGAL draco::draco)
# tinygltf is compiled in from Debian's header under a private namespace (import/tinygltf_impl.cpp):
# libdraco.so exports an older, layout-incompatible copy of tinygltf under the same symbol names.
target_compile_definitions(ivm_core PUBLIC IVM_TOOL_VERSION="${PROJECT_VERSION}")
target_compile_options(ivm_core PRIVATE -Wall -Wextra)

file(GLOB IVM_TRACER_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tracer/*.cpp)
add_library(ivm_tracer STATIC ${IVM_TRACER_SOURCES})
target_include_directories(ivm_tracer PUBLIC ${PROJECT_SOURCE_DIR}/tracer)
target_link_libraries(ivm_tracer PUBLIC ivm::loader ivm_core PRIVATE PNG::PNG)
target_compile_options(ivm_tracer PRIVATE -Wall -Wextra)
# One file per instruction set, chosen at run time (tracer.cpp). -mfma only for the explicit fmsub of
# the ahead node test (traverse_simd.h; the scalar path's std::fma rounds the same): -ffp-contract=off
# (global) keeps every other mul + add unfused, so every path rounds the same way.
set_source_files_properties(${PROJECT_SOURCE_DIR}/tracer/tracer_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(${PROJECT_SOURCE_DIR}/tracer/tracer_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f;-mavx512vl;-mfma")

# The Vulkan compute tracer (gpu/), when glslc and the Vulkan headers are here (scripts/setup.sh
# installs both); without them `ivm ... --backend vulkan` says the backend is not built (exit 3).
find_program(IVM_GLSLC NAMES glslc)
find_path(IVM_VULKAN_INCLUDE_DIR vulkan/vulkan.h)
option(IVM_WITH_VULKAN "Build the Vulkan compute tracer (needs glslc and libvulkan-dev)" ON)
if(IVM_WITH_VULKAN AND IVM_GLSLC AND IVM_VULKAN_INCLUDE_DIR)
  set(Vulkan_INCLUDE_DIRS ${IVM_VULKAN_INCLUDE_DIR})
  add_subdirectory(${PROJECT_SOURCE_DIR}/gpu ${CMAKE_BINARY_DIR}/gpu)
elseif(IVM_WITH_VULKAN)
  message(WARNING "glslc or vulkan/vulkan.h not found: building without the Vulkan backend (scripts/setup.sh installs them)")
endif()

# ivm_scene: the scene renderer (scene/): glTF + JSON scenes, effects, the combined estimator.
# OpenVDB is linked here only; scene/volume.cpp is the one file that includes it.
find_package(Imath CONFIG REQUIRED)
find_library(IVM_OPENVDB_LIBRARY openvdb REQUIRED)
file(GLOB IVM_SCENE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scene/*.cpp)
add_library(ivm_scene STATIC ${IVM_SCENE_SOURCES})
target_include_directories(ivm_scene PUBLIC ${PROJECT_SOURCE_DIR}/scene)
target_link_libraries(ivm_scene PUBLIC ivm_tracer ivm_core TBB::tbb nlohmann_json::nlohmann_json
  PRIVATE ${IVM_OPENVDB_LIBRARY} Imath::Imath)
target_compile_options(ivm_scene PRIVATE -Wall -Wextra)

file(GLOB IVM_CMD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(ivm ${IVM_CMD_SOURCES})
target_link_libraries(ivm PRIVATE ivm_core ivm_tracer ivm_accuracy ivm_scene CLI11::CLI11)
if(TARGET ivm_gpu)
  target_link_libraries(ivm PRIVATE ivm_gpu)
endif()
target_compile_options(ivm PRIVATE -Wall -Wextra)
