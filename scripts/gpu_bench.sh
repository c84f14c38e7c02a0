#!/usr/bin/env bash
# The one script a session with a GPU runs (docs/gpu.md, "On a real GPU"): it checks that the Vulkan
# tracer agrees with the CPU tracer on that GPU and times primary and incoherent rays on the dragon.
#
#   scripts/gpu_bench.sh pack   here, on the build machine: builds ivm, ivm_gpu_tests and bench_gpu
#                               and puts them, the shared libraries they need that a bare machine may
#                               lack, the Vulkan loader and the dragon into .gpu_bundle/ (ignored by
#                               git, about 45 MiB with the libraries gzipped: under the 64 MiB a
#                               device call carries).
#   scripts/gpu_bench.sh run    on the GPU machine, from the repository root, with .gpu_bundle carried:
#                               device(run, carry [".gpu_bundle"], command "bash scripts/gpu_bench.sh run",
#                               timeout_s 540). Results go to $OUT (or .gpu_bundle/results).
#   scripts/gpu_bench.sh        both in one go, on a machine that has the toolchain and a GPU.
#
# Results: device.txt (nvidia-smi, vulkaninfo), gpu_tests.txt (the agreement tests, IVM_REQUIRE_VULKAN
# set so that nothing skips for want of a device), bench_gpu.json and bench_gpu.md (the mesh converted
# with a format 1 BVHN), bench_gpu_one_level.json and .md (format 2). Copy the tables into
# docs/gpu.md with the card's name.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bundle="$root/.gpu_bundle"
mode="${1:-all}"

pack() {
    cd "$root"
    local build="${IVM_BUILD_DIR:-build}"
    [ -f "$build/build.ninja" ] || [ -f "$build/Makefile" ] || cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
    cmake --build "$build" -j"$(nproc)" --target ivm ivm_gpu_tests bench_gpu
    rm -rf "$bundle"
    mkdir -p "$bundle/bin" "$bundle/lib" "$bundle/glibc" "$bundle/data"
    cp "$build/tool/ivm" "$build/tests/ivm_gpu_tests" "$build/bench/bench_gpu" "$bundle/bin/"
    # Libraries: everything the binaries load except the C library itself, plus the Vulkan loader
    # (opened with dlopen, so ldd does not list it). glibc goes apart, used only if the machine's own
    # is older than the one these were built against.
    local lib
    for lib in $(ldd "$bundle"/bin/* | awk '/=> \//{print $3}' | sort -u); do
        case "$(basename "$lib")" in
            libc.so.*|libm.so.*|libpthread.so.*|libdl.so.*|librt.so.*) cp -L "$lib" "$bundle/glibc/" ;;
            *) cp -L "$lib" "$bundle/lib/" ;;
        esac
    done
    cp -L "$(ldconfig -p | awk '/libvulkan.so.1 /{print $NF; exit}')" "$bundle/lib/libvulkan.so.1"
    cp -L /lib64/ld-linux-x86-64.so.2 "$bundle/glibc/"
    # The libraries gzipped, as the mesh (OpenVDB and Embree alone are about 100 MiB, the dragon 32 MiB,
    # over what a device call carries; about 29 and 8 MiB packed); run unpacks them.
    tar -czf "$bundle/lib.tar.gz" -C "$bundle" lib
    rm -rf "$bundle/lib"
    local dragon="${IVM_GPU_MESH:-$root/../shared/meshes/scan/dragon_vrip.ply}"  # any mesh ivm converts
    if [ -f "$dragon" ]; then gzip -c "$dragon" >"$bundle/data/$(basename "$dragon").gz"; else echo "gpu_bench: no $dragon: the run will time generated meshes only" >&2; fi
    # .gitignore lists .gpu_bundle/, so it travels to a device machine only when carried.
    du -sh "$bundle"
    echo "gpu_bench: packed; on the GPU machine run 'bash scripts/gpu_bench.sh run' with carry [\".gpu_bundle\"]"
}

run() {
    cd "$root"
    local out="${OUT:-$bundle/results}"
    mkdir -p "$out"
    [ -d "$bundle/lib" ] || tar -xzf "$bundle/lib.tar.gz" -C "$bundle"
    local packed
    for packed in "$bundle"/data/*.gz; do [ ! -e "$packed" ] || [ -e "${packed%.gz}" ] || gunzip -k "$packed"; done
    export LD_LIBRARY_PATH="$bundle/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    # The NVIDIA driver's Vulkan manifest where the machine's loader would not look by itself.
    if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json ] &&
        ! ls /usr/share/vulkan/icd.d/nvidia* /etc/vulkan/icd.d/nvidia* >/dev/null 2>&1; then
        export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    fi
    # Run the bundle's binaries directly when the machine's C library is new enough, else through the
    # bundle's own dynamic loader and C library.
    local runner=()
    if ! "$bundle/bin/ivm" --version >/dev/null 2>&1; then
        runner=("$bundle/glibc/ld-linux-x86-64.so.2" --library-path "$bundle/glibc:$LD_LIBRARY_PATH")
        "${runner[@]}" "$bundle/bin/ivm" --version
    fi
    {
        date -u
        nvidia-smi 2>&1 || echo "(no nvidia-smi)"
        command -v vulkaninfo >/dev/null && vulkaninfo --summary 2>&1 || echo "(no vulkaninfo)"
        echo "VK_DRIVER_FILES=${VK_DRIVER_FILES:-}"
    } >"$out/device.txt" 2>&1
    # The command tests run `ivm` through the environment's IVM_BINARY.
    local ivm_wrapper="$bundle/ivm.sh"
    printf '#!/bin/sh\nexec %s "%s" "$@"\n' "${runner[*]:-}" "$bundle/bin/ivm" >"$ivm_wrapper"
    chmod +x "$ivm_wrapper"
    echo "== agreement tests" | tee "$out/gpu_tests.txt"
    IVM_REQUIRE_VULKAN=1 IVM_BINARY="$ivm_wrapper" "${runner[@]}" "$bundle/bin/ivm_gpu_tests" 2>&1 | tee -a "$out/gpu_tests.txt"
    local mesh
    mesh="$(ls "$bundle"/data/*.ply "$bundle"/data/*.obj "$bundle"/data/*.off 2>/dev/null | head -1 || true)"
    if [ -n "$mesh" ]; then
        # Both BVHN formats, two-level (format 1: trace_bvh.comp, bench_gpu.*) and one-level (format 2:
        # trace_flat.comp, bench_gpu_one_level.*), each file converted once and timed on the same rays.
        local bvh suffix
        for bvh in two-level one-level; do
            suffix=$([ "$bvh" = two-level ] && echo "" || echo "_one_level")
            echo "== converting $(basename "$mesh") with --bvh $bvh" | tee -a "$out/gpu_tests.txt"
            "${runner[@]}" "$bundle/bin/ivm" convert "$mesh" -o "$bundle/data/mesh$suffix.ivm" --bvh "$bvh" --force 2>&1 |
                tee -a "$out/gpu_tests.txt"
            echo "== bench_gpu on $(basename "$mesh"), BVHN $bvh"
            # IVM_GPU_BENCH_ARGS: e.g. "--width 320 --height 240 --rays 65536" for a quick try on lavapipe.
            # shellcheck disable=SC2086
            "${runner[@]}" "$bundle/bin/bench_gpu" --mesh "$bundle/data/mesh$suffix.ivm" --runs "${IVM_GPU_RUNS:-5}" \
                ${IVM_GPU_BENCH_ARGS:-} >"$out/bench_gpu$suffix.txt" 2>&1 ||
                { cat "$out/bench_gpu$suffix.txt"; exit 1; }
            # The JSON document, then the table.
            awk '/^$/{exit} {print}' "$out/bench_gpu$suffix.txt" >"$out/bench_gpu$suffix.json"
            awk 'f{print} /^$/{f=1}' "$out/bench_gpu$suffix.txt" >"$out/bench_gpu$suffix.md"
            cat "$out/bench_gpu$suffix.md"
        done
    fi
}

case "$mode" in
    pack) pack ;;
    run) run ;;
    all) pack && run ;;
    *) echo "usage: scripts/gpu_bench.sh [pack|run]" >&2; exit 2 ;;
esac
