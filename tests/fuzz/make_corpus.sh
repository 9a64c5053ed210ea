#!/usr/bin/env bash
# Regenerates the seed corpus tests/fuzz/corpus/<target>/ from a tiny synthesized sequence and
# hand-written files (the corpus is committed; run this only to change it). Inputs kept as
# regression_* (found by fuzzing, each with a unit test) stay.
#   tests/fuzz/make_corpus.sh CMX
# The first byte of an image or TUM-list seed selects the reader (see fuzz_image.cpp,
# fuzz_tum_lists.cpp).
set -euo pipefail
[ $# -eq 1 ] || { echo "usage: make_corpus.sh CMX" >&2; exit 2; }
cmx=$1
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
c="$here/corpus"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$cmx" -q synth "$root/scenes/drawer_open.json" --out "$work/seq" --threads 1 --set scene.image_scale=0.05 --set scene.frames=2
# Inputs that once failed (regression_*) are kept; the rest is made anew.
mkdir -p "$c"/{fuzz_image,fuzz_camera_json,fuzz_tum_lists,fuzz_npy,fuzz_ply,fuzz_options,fuzz_scene,fuzz_scene_flow}
find "$c" -type f ! -name 'regression_*' -delete
rgb=$(ls "$work/seq/rgb" | head -1)
depth=$(ls "$work/seq/depth" | head -1)
exr=$(ls "$work/seq/groundtruth/depth" | head -1)
{ printf '\x00'; cat "$work/seq/rgb/$rgb"; } > "$c/fuzz_image/rgb_png"
{ printf '\x01'; cat "$work/seq/depth/$depth"; } > "$c/fuzz_image/depth_png"
{ printf '\x06'; cat "$work/seq/groundtruth/depth/$exr"; } > "$c/fuzz_image/depth_exr"
{ printf '\x09'; cat "$work/seq/depth/$depth"; } > "$c/fuzz_image/depth_png_expected_size"
cp "$work/seq/camera.json" "$c/fuzz_camera_json/camera.json"
printf '{"width": 640, "height": 480, "fx": 525, "fy": 525, "cx": 319.5, "cy": 239.5, "depth_scale": 5000}\n' > "$c/fuzz_camera_json/tum.json"
printf '\x011.000000 rgb/1.000000.png 1.000000 depth/1.000000.png\n2.000000 rgb/2.000000.png 2.000000 depth/2.000000.png\n' > "$c/fuzz_tum_lists/associations"
printf '\x00# color images\n# timestamp filename\n1.000000 rgb/1.000000.png\n2.000000 rgb/2.000000.png\n' > "$c/fuzz_tum_lists/lists"
python3 - "$c" <<'PY'
import struct, sys
c = sys.argv[1]
def npy(path, descr, shape, data):
    header = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (descr, shape)
    header += " " * ((64 - (10 + len(header) + 1) % 64) % 64) + "\n"
    open(path, "wb").write(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + data)
npy(c + "/fuzz_npy/f32", "<f4", "(2, 3, 3)", struct.pack("<18f", *range(18)))
npy(c + "/fuzz_npy/u8", "|u1", "(5,)", bytes([0, 1, 2, 1, 0]))
npy(c + "/fuzz_npy/i32", "<i4", "(2, 2)", struct.pack("<4i", 3, -1, 7, 0))
# A 2x2 scene flow, one pixel without flow (-inf).
inf = float("-inf")
open(c + "/fuzz_scene_flow/flow", "wb").write(struct.pack("<3I", 2, 2, 3) + struct.pack("<12f", 0.01, 0, inf, 0.2, 0, 0, inf, 0, 0.001, 0, inf, -0.5))
def ply(path, props, rows):
    head = "ply\nformat binary_little_endian 1.0\nelement vertex %d\n" % len(rows)
    head += "".join("property %s %s\n" % p for p in props) + "end_header\n"
    fmt = "<" + "".join({"float": "f", "uchar": "B", "int": "i"}[t] for t, _ in props)
    open(path, "wb").write(head.encode() + b"".join(struct.pack(fmt, *r) for r in rows))
full = [("float", "x"), ("float", "y"), ("float", "z"), ("float", "nx"), ("float", "ny"), ("float", "nz"),
        ("uchar", "red"), ("uchar", "green"), ("uchar", "blue"), ("uchar", "label"), ("int", "u"), ("int", "v")]
ply(c + "/fuzz_ply/model", full, [(0.1, 0.2, 1.0, 0, 0, -1, 10, 20, 30, 1, 5, 6), (0.2, 0.1, 1.1, 0, 0, -1, 1, 2, 3, 2, 7, 8)])
ply(c + "/fuzz_ply/xyz", full[:3], [(0.1, 0.2, 1.0)])
PY
printf '{"model": {"voxel_size": 0.01, "pixel_stride": 2}, "input": {"intrinsics": [525, 525, 319.5, 239.5]}, "all": {"b": true, "i": 3, "l": -4, "u": 5, "d": 0.25, "s": "y", "vi": [1], "vd": [1.5, 2]}}\n' > "$c/fuzz_options/config.json"
printf 'model.voxel_size=0.02\nmodel.normals=knn\nall.vi=1,2,3\nall.vd=0.5,1e3\nall.s=text\n' > "$c/fuzz_options/sets"
for s in "$root"/scenes/*.json; do cp "$s" "$c/fuzz_scene/$(basename "$s" .json)"; done
echo "corpus written to $c"
