"""The 512-gust sweep (scenarios/sweeps/cs25_512_gusts.toml: 512 CS-25 1-cos gusts x 2 s of the main job) as
``flexflight sweep`` runs it on this machine's cores, and the same sweep's first cases at a base commit, side by side.

Run: python benchmarks/bench_sweep_512.py [--base REF] [--base-gradients N] [--json]

This tree runs all 512 cases (histories and the envelope included); the base commit (default ed327f8, the
measurements of the speed issue), checked out as a detached ``git worktree``, runs the same sweep with N gradients
(default 8: 32 cases), so that it ends in minutes. Both are whole ``python -m flexflight sweep`` processes with the
default workers (one per core). Reported: wall time, cases per minute, and the per-case overhead (each case's wall
time less its flight's, medians from results.csv).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEP = "scenarios/sweeps/cs25_512_gusts.toml"


def git(*args, cwd=ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def run_sweep(tree: Path, sweep: Path, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "flexflight", "sweep", str(sweep), "--out", str(out), "--json"],
                          capture_output=True, text=True, env=env, cwd=tree)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{tree}: sweep exited {done.returncode}: {done.stderr[-300:]}")
    rows = list(csv.DictReader(open(out / "results.csv")))
    flight = [float(r["sim_time_s"]) / float(r["real_time_factor"]) for r in rows]
    overhead = [float(r["wall_s"]) - f for r, f in zip(rows, flight)]
    return {"cases": len(rows), "wall_s": wall, "cases_per_minute": len(rows) / wall * 60.0,
            "case_wall_s": statistics.median(float(r["wall_s"]) for r in rows),
            "case_overhead_s": statistics.median(overhead), "case_flight_s": statistics.median(flight),
            "statuses": sorted({r["status"] for r in rows})}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="ed327f8")
    ap.add_argument("--base-gradients", type=int, default=8)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    res = {"base": args.base, "load_average_before": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="bench-512-") as tmp:
        tmp = Path(tmp)
        res["this"] = run_sweep(ROOT, ROOT / SWEEP, tmp / "this")
        base = tmp / "base"
        git("worktree", "add", "--detach", str(base), args.base)
        try:
            text = (ROOT / SWEEP).read_text()
            text = re.sub(r"count = 128", f"count = {args.base_gradients}", text)
            small = base / SWEEP
            small.write_text(text)
            run_sweep(base, small, tmp / "base-warmup")  # (the base tree's kernels compiled and cached)
            res["base_subset"] = run_sweep(base, small, tmp / "base-run")
        finally:
            git("worktree", "remove", "--force", str(base))
    res["load_average_after"] = os.getloadavg()[0]
    b, t = res["base_subset"], res["this"]
    res["ratios"] = {"cases_per_minute": t["cases_per_minute"] / b["cases_per_minute"],
                     "case_overhead": b["case_overhead_s"] / t["case_overhead_s"]}
    if args.json:
        print(json.dumps(res))
        return 0
    for name, r in (("this tree", t), (f"base {args.base}", b)):
        print(f"{name:>16s}: {r['cases']} cases in {r['wall_s']:.1f} s ({r['cases_per_minute']:.0f} per minute); per "
              f"case {r['case_wall_s']:.3f} s, of it flight {r['case_flight_s']:.3f} s, overhead "
              f"{r['case_overhead_s']:.3f} s; statuses {r['statuses']}")
    print(f"ratios: {res['ratios']['cases_per_minute']:.1f}x the cases per minute, per-case overhead "
          f"{res['ratios']['case_overhead']:.1f}x smaller; load {res['load_average_before']:.2f} -> "
          f"{res['load_average_after']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
