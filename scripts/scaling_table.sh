#!/usr/bin/env bash
# The non-rigid registration's cost against the work: one frame of the door benchmark
# (bench/bench_nonrigid.cpp, as `cmx run` tracks: frames every 2nd pixel, no warm start, 2 threads)
# at 5k, 20k, 77k and 307k model points, in the paper's mode and the deformation-graph mode
# (20 mm nodes), and at 20k points against the node count; medians of 3 repetitions, written to
# reports/scaling.{md,json}.
#   scripts/scaling_table.sh [BUILD_DIR (default build)]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
bench="$build/bench/bench_nonrigid"
[ -x "$bench" ] || { echo "scaling_table: $bench not built (configure with -DCMX_BUILD_BENCH=ON)" >&2; exit 2; }
json="$root/reports/scaling.json"
"$bench" --benchmark_filter='threads:2/frame_stride:2/icp:5/cg:10/warm:0/node_mm:' \
  --benchmark_repetitions=3 --benchmark_report_aggregates_only=true \
  --benchmark_out="$json" --benchmark_out_format=json > /dev/null
commit=$(git -C "$root" rev-parse --short HEAD)
python3 - "$json" "$root/reports/scaling.md" "$commit" <<'PY'
import json, sys
src, out, commit = sys.argv[1:]
data = json.load(open(src))
# No machine paths in the committed JSON: keep the context's host facts and the medians.
ctx = {k: data["context"].get(k) for k in ("date", "num_cpus", "mhz_per_cpu")}
rows = []
for b in data["benchmarks"]:
    if b.get("aggregate_name") != "median":
        continue
    args = dict(a.split(":") for a in b["run_name"].split("/")[1:] if ":" in a)
    rows.append({"model_points": int(b["points"]), "unknown_blocks": int(b["graph_vertices"]),
                 "node_mm": int(args["node_mm"]), "ms": round(b["real_time"], 1),
                 "assembly_ms": round(b["ms_assembly"], 1), "cg_ms": round(b["ms_cg"], 1),
                 "coarse_ms": round(b["ms_coarse"], 1), "correspondences_ms": round(b["ms_corr"], 1),
                 "door_epe_median_mm": round(b["door_epe_median_mm"], 2), "wall_drift_max_mm": round(b["wall_drift_max_mm"], 2)})
rows.sort(key=lambda r: (r["node_mm"] != 0, r["node_mm"], r["model_points"]))
json.dump({"commit": commit, "context": ctx, "rows": rows}, open(src, "w"), indent=2)
with open(out, "w") as f:
    f.write("# Non-rigid registration: time per frame against the work\n\n")
    f.write(f"`scripts/scaling_table.sh` (commit {commit}, {ctx['num_cpus']} CPUs, 2 threads): one frame of the door benchmark "
            "(bench_nonrigid: a door opening 1.5 deg per frame beside a wall, floor and background 2 m away, 640x480 frames "
            "back-projected every 2nd pixel, 5 correspondence updates, no warm start), medians of 3 repetitions. "
            "node_mm 0 = the paper's mode (one 6D block per point); > 0 = the deformation-graph mode (one per node, 30 CG "
            "iterations per step). Blocks = 6D unknowns.\n\n")
    f.write("| mode | model points | blocks | ms / frame | assembly | CG | coarse level | correspondences | door EPE median [mm] | wall drift max [mm] |\n")
    f.write("|---|---|---|---|---|---|---|---|---|---|\n")
    for r in rows:
        mode = "paper" if r["node_mm"] == 0 else f"graph {r['node_mm']} mm"
        f.write(f"| {mode} | {r['model_points']} | {r['unknown_blocks']} | {r['ms']} | {r['assembly_ms']} | {r['cg_ms']} | "
                f"{r['coarse_ms']} | {r['correspondences_ms']} | {r['door_epe_median_mm']} | {r['wall_drift_max_mm']} |\n")
PY
echo "wrote reports/scaling.md and reports/scaling.json" >&2
