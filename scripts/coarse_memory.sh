#!/bin/bash
# The coarse level's memory against cotreg_coarse_bytes (pipeline/model/cotreg.h): the Argoverse 2
# LiDAR pair of ../shared/data scaled by each factor (so a 5 cm model sees more or fewer
# superpoints), one `cotreg register --model M --rotation-search none --json` per scale, its
# superpoint counts, the estimate 8 (10 N M + 3 (N^2 + M^2)) and the peak RSS (/usr/bin/time).
# Scale 1 (the scan in metres) is refused up front on a machine with less memory than its estimate.
# Usage: scripts/coarse_memory.sh [MODEL] [DATA] [SCALES...]
#   defaults: models/cotreg-cpu-small-v1.bin ../shared/data 0.1 0.2 0.3 0.4 1
# env: THREADS (1), COTREG_BIN, OUT (a temporary folder for the scaled clouds; removed at the end).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
MODEL=${1:-$ROOT/models/cotreg-cpu-small-v1.bin}
DATA=${2:-$ROOT/../shared/data}
shift $(($# > 2 ? 2 : $#))
SCALES=${*:-0.1 0.2 0.3 0.4 1}
BIN=${COTREG_BIN:-$ROOT/build/cotreg}
OUT=${OUT:-$(mktemp -d)}
trap 'rm -rf "$OUT"' EXIT
SRC=$DATA/lidar_av2_pair/315966265259836000.ply
TGT=$DATA/lidar_av2_pair/315966265360032000.ply
echo "| scale | points (src / tgt) | superpoints (src / tgt) | estimate GiB | peak RSS GiB | RSS / estimate | seconds | status |"
echo "|---|---|---|---|---|---|---|---|"
for s in $SCALES; do
  python3 - "$SRC" "$TGT" "$s" "$OUT" <<'PY'
import struct, sys
src, tgt, s, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
for path, name in ((src, "src"), (tgt, "tgt")):
    b = open(path, "rb").read()
    head = b[:b.index(b"end_header\n") + len(b"end_header\n")].decode()
    assert "format binary_little_endian" in head and head.count("property float") == 3, path + ": expected x y z float32"
    n = int(next(l for l in head.split("\n") if l.startswith("element vertex")).split()[2])
    pts = struct.unpack_from("<%df" % (3 * n), b, len(head))
    body = struct.pack("<%df" % (3 * n), *(v * s for v in pts))
    hdr = "ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nend_header\n" % n
    open("%s/%s.ply" % (out, name), "wb").write(hdr.encode() + body)
PY
  set +e
  OMP_WAIT_POLICY=PASSIVE /usr/bin/time -f "%M %e" -o "$OUT/time.txt" "$BIN" register "$OUT/src.ply" "$OUT/tgt.ply" \
    --model "$MODEL" --rotation-search none --threads "${THREADS:-1}" --json > "$OUT/out.txt" 2> "$OUT/err.txt"
  set -e
  python3 - "$s" "$OUT" <<'PY'
import json, sys
s, out = sys.argv[1], sys.argv[2]
rss_kb, secs = open(out + "/time.txt").read().split()[-2:]
rss = float(rss_kb) * 1024 / 2**30
lines = open(out + "/out.txt").read().strip().split("\n")
try:
    j = json.loads(lines[-1])
except (ValueError, IndexError):
    err = open(out + "/err.txt").read().strip().split("\n")[-1]
    print("| %s | | | | %.2f | | %s | %s |" % (s, rss, secs, err[:240]))
    sys.exit(0)
n = j["n_points"]
N, M = n["src_superpoints"], n["tgt_superpoints"]
est = 8 * (10 * N * M + 3 * (N * N + M * M)) / 2**30  # cotreg_coarse_bytes
print("| %s | %d / %d | %d / %d | %.2f | %.2f | %.2f | %s | %s |" % (s, n["src_down"], n["tgt_down"], N, M, est, rss, rss / est, secs, j["status"]))
PY
done
