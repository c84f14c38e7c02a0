#!/bin/bash
# Before/after timing of two bench_convert builds on a shared machine: runs A and B alternately,
# ROUNDS times, `-n 5` each (so both see the same load over time), then prints a Markdown table of the
# per-phase medians over all repetitions, A (before) against B (after), with the process CPU totals.
#   scripts/bench_convert_paired.sh ROUNDS BENCH_A BENCH_B [MESH]
# JSON and text of every run stay in $OUT_DIR (default /tmp/bench_convert_paired).
set -eu
rounds=$1; a=$2; b=$3; mesh=${4:-}
d=${OUT_DIR:-/tmp/bench_convert_paired}; rm -rf "$d"; mkdir -p "$d"
for r in $(seq 1 $rounds); do
  /usr/bin/time -f "A cpu %U %S" -a -o $d/cpu.txt "$a" $mesh -n 5 --no-write --json $d/a$r.json > $d/a$r.txt 2>&1
  /usr/bin/time -f "B cpu %U %S" -a -o $d/cpu.txt "$b" $mesh -n 5 --no-write --json $d/b$r.json > $d/b$r.txt 2>&1
done
D="$d" python3 - <<'PY'
import json,glob,os,statistics as st
d=os.environ['D']
def load(p):
    return [json.load(open(f)) for f in sorted(glob.glob(f'{d}/{p}*.json'))]
A,B=load('a'),load('b')
phases=['read','clean','cluster','reorigin','exact_check','ivm','prepare_other','serialize']
def med(runs,ph):
    return st.median([s for j in runs for s in j['phases'][ph]['seconds']])
def medafter(runs): return st.median([s for j in runs for s in j['after_read']['seconds']])
tris=A[0]['triangles']
print('| phase | before s | after s | before tris/s | after tris/s | speed-up |')
print('|---|---:|---:|---:|---:|---:|')
for ph in phases:
    a,b=med(A,ph),med(B,ph)
    print(f'| {ph} | {a:.4f} | {b:.4f} | {tris/a:.3g} | {tris/b:.3g} | {a/b:.2f}x |')
a,b=medafter(A),medafter(B)
print(f'| **after read** | **{a:.4f}** | **{b:.4f}** | **{tris/a:.3g}** | **{tris/b:.3g}** | **{a/b:.2f}x** |')
om=st.median([s for j in A+B for s in j['peer_openmesh_read']['seconds']])
print(f'| peer OpenMesh read_mesh | {om:.4f} | | | | |')
print('samples per phase:', len([s for j in A for s in j['phases']['read']['seconds']]))
print('load before/after (first A, last B):', A[0]['environment']['load_average_before'], '/', B[-1]['environment']['load_average_after'])
print(open(f'{d}/cpu.txt').read().strip())
print('hash A', A[0]['output']['fnv1a64'], 'B', B[0]['output']['fnv1a64'], 'det', all(j['output']['deterministic'] for j in A+B))
PY
