#!/bin/bash
# Where a conversion cannot use a second thread: a one-thread perf profile of bench_convert_stages
# (one repetition, as a one-shot `ivm convert` runs), each sample counted for its stage and as
# "serial" when no TBB parallel loop is on its stack. Serial seconds are what a second thread
# cannot share (Amdahl: a two-thread run needs at least serial + (total - serial) / 2), so the
# table shows where the parallel speed-up is lost without a quiet machine to time it on: wall
# time of a two-thread run on this shared VM moves with the other sessions' load, the profile's
# split much less. Times are perf-sampled on one thread (slower than without perf), compare
# builds with each other, not with bench_convert.
#
#   scripts/convert_serial_profile.sh BENCH_CONVERT_STAGES [MESH] [SAMPLES_PER_S]
#
# Needs perf (Debian: linux-perf; not in scripts/setup.sh, an optional tool) and python3.
set -eu
bench=$1; mesh=${2:-}; hz=${3:-2000}
command -v perf > /dev/null || { echo "convert_serial_profile: perf not found (Debian package linux-perf)" >&2; exit 3; }
d=$(mktemp -d); trap 'rm -rf "$d"' EXIT
perf record -q -F "$hz" --call-graph dwarf,32768 -o "$d/perf.data" "$bench" $mesh -n 1 > "$d/bench.txt" 2>&1
perf script -i "$d/perf.data" -F comm,tid,ip,sym 2> /dev/null > "$d/stacks.txt"
HZ=$hz python3 - "$d/stacks.txt" <<'PY'
import collections, os, re, sys
hz = float(os.environ['HZ'])
stacks, cur = [], []
for line in open(sys.argv[1]):
    line = line.rstrip('\n')
    if not line.strip():
        if cur: stacks.append(cur)
        cur = []
        continue
    if not line.startswith((' ', '\t')):  # the sample's header (command, thread): a new stack follows
        cur = []
        continue
    parts = line.strip().split(' ', 1)
    cur.append(parts[1] if len(parts) > 1 else '')
if cur: stacks.append(cur)
# A frame of a TBB parallel algorithm (its task bodies run under these on every thread).
parallel = re.compile(r'start_for|start_reduce|parallel_invoke|quick_sort|start_deterministic|'
                      r'function_invoker|invoke_subroutine|tbb::detail::r1')
stages = ['cleanTriangles', 'orderTriangles', 'chooseOrigins', 'buildClusterVertices', 'storeAllLocalPositions',
          'exactCheck', 'computeIvms', 'buildStoredBvh', 'serializeIvm']
total, serial, leaves = collections.Counter(), collections.Counter(), collections.Counter()
for st in stacks:
    if not any('runStages' in f for f in st): continue
    stage = next((s for f in st for s in stages if f.startswith('ivm::' + s)), '(between stages)')
    total[stage] += 1
    if not any(parallel.search(f) for f in st):
        serial[stage] += 1
        leaves[(stage, st[0][:70])] += 1
print('| stage | sampled s | of it serial s | serial share |')
print('|---|---:|---:|---:|')
for s in stages + ['(between stages)']:
    if total[s]: print(f'| {s} | {total[s]/hz:.4f} | {serial[s]/hz:.4f} | {100*serial[s]/total[s]:.0f} % |')
T, S = sum(total.values()) / hz, sum(serial.values()) / hz
print(f'| **all** | **{T:.4f}** | **{S:.4f}** | **{100*S/T:.0f} %** |')
print(f'\nAmdahl bound for 2 threads: speed-up at most {T/(S+(T-S)/2):.2f}x')
print('\nlongest serial leaves (stage, function):')
for (s, f), c in leaves.most_common(12): print(f'  {c/hz:.4f}  {s}  {f}')
PY
