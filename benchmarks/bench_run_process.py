"""`flexflight run` as a user meets it, at a base commit and in this working tree, side by side: the whole process
warm (start-up, loading, trim, flight, exit), the run's own wall time with the trim, and the first run after a
fresh install (an empty numba cache: every kernel compiled), with the time to its first line of output.

Run: python benchmarks/bench_run_process.py [--base REF] [--repeat N] [--cold N] [--scenario NAME.toml] [--json]

The base commit (default ed327f8, the measurements of the speed issue) is checked out as a detached ``git worktree``
in a temporary directory; each measurement is a fresh ``python -m flexflight run SCENARIO --out /dev/null --json``
with ``PYTHONPATH`` set to that tree's ``src`` or this one's, the trees interleaved run by run so that a busy machine
slows both alike. Warm runs share the trees' own numba caches (one untimed run each first); cold runs get an empty
``NUMBA_CACHE_DIR`` each. Prints medians and the ratios base / this tree.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def git(*args, cwd=ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def run_process(tree: Path, scenario: Path, cache: str | None = None) -> dict:
    """One ``flexflight run`` of ``scenario`` with ``tree``'s sources: the whole process's wall time and the time to
    its first byte of output (stdout or stderr); warm (``cache`` None), with ``--json``, its summary's wall_s (trim
    included) and real-time factor too; cold, without it (the progress lines a user sees first)."""
    json_out = cache is None
    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # a user's interpreter writes its bytecode cache
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "flexflight", "run", str(scenario), "--out", os.devnull]
                            + (["--json"] if json_out else []),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=tree)
    first, out, err = None, b"", b""
    streams = {proc.stdout.fileno(): "out", proc.stderr.fileno(): "err"}
    while streams:
        ready, _, _ = select.select(list(streams), [], [], 1.0)
        for fd in ready:
            chunk = os.read(fd, 65536)
            if not chunk:
                del streams[fd]
                continue
            first = time.perf_counter() - t0 if first is None else first
            if streams[fd] == "out":
                out += chunk
            else:
                err += chunk
    proc.wait()
    total = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{tree}: flexflight run exited {proc.returncode}: {err.decode()[-300:]}")
    row = {"process_s": total, "first_output_s": first if first is not None else total}
    if json_out:
        summary = json.loads(out.decode().strip().splitlines()[-1])
        row.update(wall_s=summary["wall_s"], with_trim=summary["sim_time_s"] / summary["wall_s"],
                   real_time_factor=summary["real_time_factor"])
    return row


def measure(base: Path, here: Path, scenario: str, repeat: int, cold: int) -> dict:
    trees = {"base": base, "this": here}
    rows = {name: {"warm": [], "cold": []} for name in trees}
    for name, tree in trees.items():  # warm-up: each tree's own cache filled
        run_process(tree, tree / "scenarios" / scenario)
    for _ in range(repeat):
        for name, tree in trees.items():
            rows[name]["warm"].append(run_process(tree, tree / "scenarios" / scenario))
    with tempfile.TemporaryDirectory(prefix="bench-cold-") as tmp:
        for k in range(cold):
            for name, tree in trees.items():
                cache = Path(tmp) / f"{name}-{k}"
                cache.mkdir()
                rows[name]["cold"].append(run_process(tree, tree / "scenarios" / scenario, str(cache)))
    out = {}
    for name in trees:
        med = {}
        for kind in ("warm", "cold"):
            runs = rows[name][kind]
            if runs:
                med[kind] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        out[name] = med
    ratios = {}
    for kind in ("warm", "cold"):
        if kind in out["base"]:
            b, t = out["base"][kind], out["this"][kind]
            ratios[kind] = {"process": b["process_s"] / t["process_s"]}
            if "with_trim" in t:
                ratios[kind]["with_trim"] = t["with_trim"] / b["with_trim"]
    return {"scenario": scenario, "repeat": repeat, "cold": cold, "medians": out, "ratios": ratios,
            "load_average": os.getloadavg()[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="ed327f8")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cold", type=int, default=1, help="first runs after a fresh install per tree (default 1)")
    ap.add_argument("--scenario", default="hale_gust.toml")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-base-") as tmp:
        base = Path(tmp) / "base"
        git("worktree", "add", "--detach", str(base), args.base)
        try:
            res = measure(base, ROOT, args.scenario, args.repeat, args.cold)
        finally:
            git("worktree", "remove", "--force", str(base))
    res["base"] = args.base
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"flexflight run {args.scenario}: base {args.base} against this tree, medians "
          f"(warm {args.repeat}, cold {args.cold}); load {res['load_average']:.2f}")
    for kind in ("warm", "cold"):
        if kind not in res["medians"]["base"]:
            continue
        for name in ("base", "this"):
            m = res["medians"][name][kind]
            line = f"  {kind:4s} {name:4s}: process {m['process_s']:6.2f} s, first output {m['first_output_s']:5.2f} s"
            if "wall_s" in m:
                line += (f", run {m['wall_s']:6.3f} s ({m['with_trim']:6.2f}x with trim, "
                         f"{m['real_time_factor']:6.1f}x flight)")
            print(line)
        r = res["ratios"][kind]
        print(f"  {kind:4s} ratios: process {r['process']:.2f}x faster"
              + (f", with-trim real-time factor {r['with_trim']:.2f}x" if "with_trim" in r else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
