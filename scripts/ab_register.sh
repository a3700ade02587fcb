#!/usr/bin/env bash
# A/B of two cotreg builds on `cotreg register` with a model, alternating base and new in every
# round so that the machine's drift hits both alike. One thread. Checks that both builds write
# the same correspondences (--save-corr, byte for byte) and the same pose.
#
#   scripts/ab_register.sh BASE_BUILD NEW_BUILD [ROUNDS=2] [MODEL=models/cotreg-cpu-wide-v2ts.bin]
#
# env: DATA (default ../shared/data), EXTRA (more register flags for both, e.g.
# "--rotation-search none" for one pass; the default is the model's stored search).
# The pair is the demo's: 3DMatch 7-scenes-redkitchen cloud_bin_6 -> cloud_bin_0 (.ds025).
# A base build of an earlier commit:
#   git worktree add /tmp/base REV && cmake -S /tmp/base -B /tmp/base/build -DCMAKE_BUILD_TYPE=Release \
#     -DCOTREG_DATA_DIR=$PWD/../shared/data && cmake --build /tmp/base/build --target cotreg -j2
set -euo pipefail
[ $# -ge 2 ] || { sed -n 2,13p "$0" >&2; exit 2; }
base=$1/cotreg new=$2/cotreg rounds=${3:-2} model=${4:-models/cotreg-cpu-wide-v2ts.bin}
for b in "$base" "$new"; do [ -x "$b" ] || { echo "ab_register.sh: no executable $b" >&2; exit 1; }; done
frag="${DATA:-../shared/data}/3dmatch/fragments/7-scenes-redkitchen"
src="$frag/cloud_bin_6.ds025.ply" tgt="$frag/cloud_bin_0.ds025.ply"
for f in "$src" "$tgt" "$model"; do [ -s "$f" ] || { echo "ab_register.sh: $f missing" >&2; exit 1; }; done
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for r in $(seq 1 "$rounds"); do
  line="round $r:"
  for side in base new; do
    bin=$base; [ "$side" = new ] && bin=$new
    # shellcheck disable=SC2086
    /usr/bin/time -f "%e %U" -o "$tmp/time_$side" "$bin" register "$src" "$tgt" --model "$model" --threads 1 \
        --save-corr "$tmp/corr_$side.npy" ${EXTRA:-} > "$tmp/out_$side.txt"
    read -r wall user < "$tmp/time_$side"
    line="$line $side ${wall} s wall (${user} s user),"
  done
  same=different
  if cmp -s "$tmp/corr_base.npy" "$tmp/corr_new.npy" &&
     diff -q <(grep -v '^time' "$tmp/out_base.txt") <(grep -v '^time' "$tmp/out_new.txt") > /dev/null; then
    same=identical
  fi
  echo "$line correspondences and pose $same"
done
