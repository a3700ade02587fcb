#!/usr/bin/python3
"""Side-by-side: our FPFH + RANSAC (build/cotreg) vs the Open3D peers, in one go.

Part A, whole pipeline: `cotreg register SRC TGT --voxel V` against
../shared/peers/open3d_fpfh_ransac.py on every pair of the listed ../shared/data folders
(same voxel, normals 2v/30, FPFH 5v/100, mutual filter, RANSAC distance 1.5v, ransac_n 3,
edge 0.9 + distance checkers, 50000 iterations, confidence 0.999, OMP_NUM_THREADS for both).
Success = RMSE < 0.2 m (T_est vs T_gt over the source cloud). Each pair runs
`cotreg register` and the peer back to back (alternating which goes first), so both see the
same machine load. Times exclude file reading:
ours = downsample + normals + FPFH + matching + RANSAC (`register --json` times_s.total);
Open3D = times_s.features + times_s.ransac of the peer's JSON.

Part B, RANSAC alone on identical correspondences: `cotreg ransac CORR.npy` against
../shared/peers/open3d_ransac_corr.py (distance 0.05, ransac_n 3, edge + distance checkers,
50000 iterations, confidence 1 = every iteration runs: the peers' (50000, 1000) criteria).
Inputs: make_synthetic.py's 5000-correspondence pair (30 % planted inliers) and Open3D's own
mutual FPFH matches of each real 3DMatch pair (written by open3d_fpfh_ransac.py --save-corr).
Both scores are reported: correspondence inliers (what we maximise) and Open3D's fitness.

Usage: /usr/bin/python3 scripts/bench_vs_open3d.py [--build build] [--data ../shared/data]
       [--out bench_out] [--threads 2] [--only 3dmatch,bunny,...] [--rgbd-limit N]
Prints Markdown tables; writes <out>/bench.json. The last line is one JSON object.
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

DATASETS = [  # (folder, voxel)
    ("3dmatch", 0.025),
    ("bunny", 0.005),
    ("lidar_av2_pair", 0.25),
    ("rgbd_sequence", 0.025),
]


def run_json(cmd, env):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    lines = [l for l in p.stdout.strip().splitlines() if l.startswith("{")]
    if not lines:
        raise RuntimeError("no JSON from %s (exit %d): %s" % (" ".join(cmd), p.returncode, p.stderr[-2000:]))
    return json.loads(lines[-1])


def write_gt(T, path):
    with open(path, "w") as fh:
        for r in range(4):
            fh.write(" ".join("%.12e" % T[r][c] for c in range(4)) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data"))
    ap.add_argument("--peers", default=None, help="default: <data>/../peers")
    ap.add_argument("--out", default="bench_out")
    ap.add_argument("--threads", default="2")
    ap.add_argument("--only", default=None, help="comma-separated dataset folders")
    ap.add_argument("--rgbd-limit", type=int, default=0, help="first N rgbd_sequence pairs only (0 = all 147)")
    ap.add_argument("--seed", type=int, default=0, help="RANSAC seed of both sides in part A (Open3D: its global RNG)")
    ap.add_argument("--skip-a", action="store_true")
    ap.add_argument("--skip-b", action="store_true")
    args = ap.parse_args()
    data = os.path.abspath(args.data)
    peers = os.path.abspath(args.peers or os.path.join(data, "..", "peers"))
    cotreg = os.path.join(os.path.abspath(args.build), "cotreg")
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS=args.threads)
    py = "/usr/bin/python3"
    report = {"threads": args.threads, "part_a": {}, "part_b": []}
    only = set(args.only.split(",")) if args.only else None

    if not args.skip_a:
        print("## A. FPFH + RANSAC, whole pipeline (OMP_NUM_THREADS=%s)\n" % args.threads)
        print("| dataset | voxel | pairs | ours: success (RMSE<0.2) | Open3D: success | ours: time/pair (s) | Open3D: time/pair (s) | ratio ours/Open3D | ours: official RR | Open3D: official RR |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for folder, voxel in DATASETS:
            if only and folder not in only:
                continue
            ds = os.path.join(data, folder)
            # the pair list cotreg resolves (cloud paths + T), shared by both sides
            list_path = os.path.join(out, "pairs_" + folder + ".txt")
            subprocess.run([cotreg, "convert", ds, list_path], check=True, stdout=subprocess.DEVNULL, env=env)
            pairs = read_pair_list(list_path)
            if folder == "rgbd_sequence" and args.rgbd_limit:
                pairs = pairs[:args.rgbd_limit]
            scenes = read_3dmatch_ids(ds) if folder == "3dmatch" else None
            rows = []
            o3d_succ = ours_succ = o3d_rr_ok = ours_rr_ok = rr_counted = 0
            o3d_time = ours_time = 0.0
            for i, (src, tgt, T_gt) in enumerate(pairs):
                gt_path = os.path.join(out, "gt_tmp.txt")
                write_gt(T_gt, gt_path)
                ocmd = [cotreg, "register", src, tgt, "--gt", gt_path, "--voxel", str(voxel), "--seed", str(args.seed), "--json"]
                pcmd = [py, os.path.join(peers, "open3d_fpfh_ransac.py"), src, tgt, "--gt", gt_path,
                        "--voxel", str(voxel), "--seed", str(args.seed), "--quiet"]
                if folder == "3dmatch":
                    pcmd += ["--save-corr", os.path.join(out, "o3d_corr_3dmatch_%d.npy" % i)]
                # interleave (alternating order) so that both see the same machine load
                if i % 2 == 0:
                    u = run_json(ocmd, env)
                    o = run_json(pcmd, env)
                else:
                    o = run_json(pcmd, env)
                    u = run_json(ocmd, env)
                t = o["times_s"]["features"] + o["times_s"]["ransac"]
                m = o["metrics"]["ransac"]
                o3d_succ += m["success_rmse20"]
                o3d_time += t
                ours_succ += u["metrics"]["success_rmse20"]
                ours_time += u["times_s"]["total"]
                row = {"source": src, "target": tgt, "ours_rmse": u["metrics"]["rmse_m"],
                       "ours_success": u["metrics"]["success_rmse20"], "ours_time": u["times_s"]["total"],
                       "o3d_rmse": m["rmse_m"], "o3d_success": m["success_rmse20"], "o3d_time": t,
                       "ours_rre": u["metrics"]["rre_deg"], "o3d_rre": m["rot_err_deg"]}
                if scenes is not None:
                    scene, tid, sid = scenes[i]
                    info = read_info(ds, scene, tid, sid)
                    if info is not None and sid - tid > 1:
                        rr_counted += 1
                        row["ours_rr_error2"] = rr_error2(T_gt, u["T"], info)
                        row["o3d_rr_error2"] = rr_error2(T_gt, o["T"]["ransac"], info)
                        ours_rr_ok += row["ours_rr_error2"] < 0.04
                        o3d_rr_ok += row["o3d_rr_error2"] < 0.04
                rows.append(row)
                print("  %s %d/%d ours %.3fs rmse %.3f | open3d %.3fs rmse %.3f" % (folder, i + 1, len(pairs), row["ours_time"],
                      row["ours_rmse"], t, m["rmse_m"]), file=sys.stderr, flush=True)
            n = len(rows)
            rr_ours = "%d/%d" % (ours_rr_ok, rr_counted) if scenes is not None else "-"
            rr_o3d = "%d/%d" % (o3d_rr_ok, rr_counted) if scenes is not None else "-"
            print("| %s | %.3f | %d | %d | %d | %.3f | %.3f | %.2f | %s | %s |" % (folder, voxel, n, ours_succ, o3d_succ, ours_time / n,
                  o3d_time / n, ours_time / o3d_time, rr_ours, rr_o3d), flush=True)
            report["part_a"][folder] = {"voxel": voxel, "pairs": n, "ours_success": ours_succ, "o3d_success": o3d_succ,
                                        "ours_time_per_pair": ours_time / n, "o3d_time_per_pair": o3d_time / n,
                                        "time_ratio": ours_time / o3d_time, "rr_ours": rr_ours, "rr_o3d": rr_o3d, "rows": rows}

    if not args.skip_b:
        print("\n## B. RANSAC alone on identical correspondences (50000 iterations, confidence 1, distance 0.05)\n")
        print("| input | K | GT inlier ratio | ours: corr. inliers | Open3D: corr. inliers | ours: Open3D fitness | Open3D: fitness | ours: RRE (deg) | Open3D: RRE (deg) | ours: time (s) | Open3D: time (s) | speed-up |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        syn = os.path.join(out, "synthetic")
        run_json([py, os.path.join(peers, "make_synthetic.py"), "--out", syn, "--seed", "2", "--inlier-ratio", "0.3",
                  "--n-corr", "5000", "--format", "npy"], env)
        inputs = [("synthetic 30 %", os.path.join(syn, "corr.npy"), os.path.join(syn, "gt.txt"))]
        for i in range(5):
            c = os.path.join(out, "o3d_corr_3dmatch_%d.npy" % i)
            if os.path.exists(c):
                g = os.path.join(out, "gt_3dmatch_%d.txt" % i)
                write_gt(pair_gt(os.path.join(data, "3dmatch"), i), g)
                inputs.append(("3DMatch pair %d (Open3D FPFH)" % i, c, g))
        for name, corr, gt in inputs:
            o = run_json([py, os.path.join(peers, "open3d_ransac_corr.py"), corr, "--gt", gt, "--repeat", "3", "--seed", "0", "--quiet"], env)
            u = run_json([cotreg, "ransac", corr, "--gt", gt, "--repeat", "3", "--json"], env)
            row = {"input": name, "K": u["K"], "gt_ir": u["gt_inlier_ratio"], "ours_inliers": u["corr_inliers"],
                   "o3d_inliers": o["n_inliers_est"], "ours_fitness": u["open3d_fitness"], "o3d_fitness": o["fitness"],
                   "ours_rre": u["rre_deg"], "o3d_rre": o["metrics"]["rot_err_deg"], "ours_time": u["time_s"],
                   "o3d_time": o["time_s"], "ours_iterations": u["iterations"]}
            report["part_b"].append(row)
            print("| %s | %d | %.4f | %d | %d | %.4f | %.4f | %.2f | %.2f | %.4f | %.4f | %.1fx |" % (
                name, row["K"], row["gt_ir"], row["ours_inliers"], row["o3d_inliers"], row["ours_fitness"], row["o3d_fitness"],
                row["ours_rre"], row["o3d_rre"], row["ours_time"], row["o3d_time"], row["o3d_time"] / row["ours_time"]), flush=True)

    with open(os.path.join(out, "bench.json"), "w") as fh:
        json.dump(report, fh, indent=1)
    print(json.dumps({"part_a": {k: {kk: vv for kk, vv in v.items() if kk != "rows"} for k, v in report["part_a"].items()},
                      "part_b": report["part_b"]}))


def read_pair_list(path):
    """Our pair-list format: SOURCE TARGET T(16); '#' comment lines."""
    out = []
    with open(path) as fh:
        for line in fh:
            tok = line.split()
            if not tok or tok[0].startswith("#"):
                continue
            v = [float(x) for x in tok[2:18]]
            out.append((tok[0], tok[1], [v[0:4], v[4:8], v[8:12], v[12:16]]))
    return out


def pair_gt(ds, i):
    """T_gt of line i of a 3dmatch-like pairs.txt (comment lines skipped)."""
    rows = []
    with open(os.path.join(ds, "pairs.txt")) as fh:
        for line in fh:
            tok = line.split()
            if tok and not tok[0].startswith("#"):
                v = [float(x) for x in tok[-16:]]
                rows.append([v[0:4], v[4:8], v[8:12], v[12:16]])
    return rows[i]


def read_3dmatch_ids(ds):
    """(scene, target_id, source_id) per line of a 3dmatch pairs.txt."""
    out = []
    with open(os.path.join(ds, "pairs.txt")) as fh:
        for line in fh:
            tok = line.split()
            if tok and not tok[0].startswith("#"):
                out.append((tok[0], int(tok[1]), int(tok[2])))
    return out


def read_info(ds, scene, tid, sid):
    import numpy as np
    path = os.path.join(ds, "gt_subset", scene, "gt.info")
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        lines = [l.split() for l in fh if l.strip()]
    for k in range(0, len(lines), 7):
        if int(lines[k][0]) == tid and int(lines[k][1]) == sid:
            return np.array([[float(x) for x in lines[k + 1 + r]] for r in range(6)])
    return None


def rr_error2(T_gt, T_est, info):
    """Official 3DMatch e^2 (peer-spec §6.2): xi = [dt; q_xyz] of T_gt^-1 T_est, w >= 0."""
    import numpy as np
    from scipy.spatial.transform import Rotation
    dT = np.linalg.inv(np.array(T_gt)) @ np.array(T_est)
    q = Rotation.from_matrix(dT[:3, :3]).as_quat()  # x, y, z, w
    if q[3] < 0:
        q = -q
    xi = np.concatenate([dT[:3, 3], q[:3]])
    return float(xi @ info @ xi / info[0, 0])


if __name__ == "__main__":
    sys.exit(main())
