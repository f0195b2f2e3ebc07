"""vibly's viability kernels against ours, on the same grids, in one run (issue 24;
benchmarks/RESULTS.md, "Viability kernels against vibly"; docs/viability.md).

vibly (github:sheim/vibly, Heim & Spröwitz, IEEE T-RO 2019) is not a dependency of
jaxbasin: it runs in a throwaway virtual environment of its own, which this script calls
as a subprocess. Make that environment once (vibly at commit 73d5c15):

    mkdir -p /tmp/vibly_src
    git -C PATH/TO/vibly archive 73d5c15 | tar -x -C /tmp/vibly_src   # or a clone
    # NumPy >= 2.4 turns vibly's hovership ceiling event, which returns the length-1 array
    # ``x - CEILING``, into a TypeError inside scipy's brentq ("only 0-dimensional arrays
    # can be converted to Python scalars"). The one-line fix, in models/hovership.py:
    sed -i 's/        return x - CEILING/        return x[0] - CEILING/' \\
        /tmp/vibly_src/models/hovership.py
    python3 -m venv /tmp/vibly_venv
    /tmp/vibly_venv/bin/pip install numpy scipy numba
    /tmp/vibly_venv/bin/pip install --no-deps /tmp/vibly_src

and run, from the repository root, in jaxbasin's environment:

    python benchmarks/vibly.py [--systems slip,hovership] [--vibly-python PATH]
                               [--vibly-serial] [--rounds 2] [--out runs/vibly]
                               [--save-reference docs/results]

``--vibly-python`` (default ``$VIBLY_PYTHON``, else ``/tmp/vibly_venv/bin/python``) is the
environment's interpreter. For each system, vibly's demo (``demos/computeQ_<system>.py``:
its parameters, grids and settings; ``compute_Q_map`` with ``parallel=True``, a process
pool over the machine's cores, unless ``--vibly-serial``) and then
``jaxbasin.problems.viability.run_viability`` on the same grids; ours is timed ``--rounds``
times after one compiling run, and the best round is reported (vibly's one run takes
minutes). Prints and writes ``OUT/vibly.json``: both transition rates (pairs per second of
the transition map, vibly's ``compute_Q_map`` against our map with compilation excluded),
their ratio, the load average, and the comparison of the kernels (IoU of kernel and viable
set, equal failure flags, pairs whose successor bin differs).

``--save-reference DIR`` also writes vibly's arrays (``DIR/vibly_<system>.npz``:
``s_grid_0``, ``a_grid_0``, ``Q_map``, ``Q_F``, ``s_next``, ``Q_V``, ``S_V``, ``S_M``,
``Q_on_grid``) and how they were made (``DIR/vibly_<system>.json``): the frozen vibly
output that ``tests/test_viability_vibly.py`` compares our kernels with.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DEFAULT_VIBLY_PYTHON = "/tmp/vibly_venv/bin/python"

#: What runs inside vibly's environment: vibly's demo for one system (its parameters, grids
#: and calls, as in ``demos/computeQ_slip.py`` and ``demos/computeQ_hovership.py``), timed,
#: with the raw successor states kept (``keep_coords``) and the arrays written to argv[2].
VIBLY_WORKER = r'''
import json, multiprocessing as mp, resource, sys, time, warnings
import numpy as np
import viability as vibly

if mp.get_start_method(allow_none=True) != "fork":
    mp.set_start_method("fork")
system, out, parallel = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
warnings.filterwarnings("ignore", category=DeprecationWarning)
if system == "slip":
    import models.slip as model
    p = {"mass": 80.0, "stiffness": 8200.0, "resting_length": 1.0, "gravity": 9.81,
         "angle_of_attack": 1 / 5 * np.pi, "actuator_resting_length": 0}
    x0 = model.reset_leg(np.array([0, 0.85, 5.5, 0, 0, 0, 0], dtype=float), p)
    p["x0"] = x0
    p["total_energy"] = model.compute_total_energy(x0, p)
    s_grid = (np.linspace(0.1, 1, 181)[:-1],)
    a_grid = (np.linspace(-10 / 180 * np.pi, 70 / 180 * np.pi, 161),)
    check_grid = False
else:
    import models.hovership as model
    p = {"n_states": 1, "base_gravity": 0.1, "gravity": 1, "thrust": 0, "max_thrust": 0.8,
         "ceiling": 2, "control_frequency": 1}
    x0 = np.array([0.5])
    s_grid = (np.linspace(-0.0, p["ceiling"], 201),)
    a_grid = (np.linspace(0.0, p["max_thrust"], 161),)
    check_grid = True
p_map = model.p_map
p_map.p, p_map.x, p_map.sa2xp, p_map.xp2s = p, x0, model.sa2xp, model.xp2s
grids = {"states": s_grid, "actions": a_grid}
def cpu():
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime
c0, t0 = cpu(), time.perf_counter()
result = vibly.compute_Q_map(grids, p_map, check_grid=check_grid, keep_coords=True,
                             parallel=parallel)
seconds, cpu_s = time.perf_counter() - t0, cpu() - c0  # the pool's workers are reaped
q_map, q_fail = result.q_map, result.q_fail
on_grid = result.q_on_grid if check_grid else np.zeros(q_map.shape, bool)
# The demos' starting sets: slip: compute_QV(Q_map, grids) (Q_V = Q_map != 0),
# hovership: ~Q_F with Q_on_grid.
t1 = time.perf_counter()
if system == "slip":
    q_v, s_v = vibly.compute_QV(q_map, grids)
else:
    q_v, s_v = vibly.compute_QV(q_map, grids, ~q_fail, Q_on_grid=on_grid)
qv_seconds = time.perf_counter() - t1
s_m = vibly.project_Q2S(q_v, grids, proj_opt=np.mean)
np.savez(out, s_grid_0=s_grid[0], a_grid_0=a_grid[0], Q_map=q_map, Q_F=q_fail,
         s_next=result.q_reached.reshape(q_map.shape), Q_V=q_v, S_V=s_v, S_M=s_m,
         Q_on_grid=on_grid)
print(json.dumps({"compute_Q_map_s": seconds, "compute_Q_map_cpu_s": cpu_s,
                  "compute_QV_s": qv_seconds,
                  "pairs": int(q_map.size), "parallel": parallel,
                  "processes": mp.cpu_count() if parallel else 1,
                  "numpy": np.__version__}))
'''


def run_vibly(system: str, python: str, parallel: bool, out: Path) -> dict:
    """vibly's demo for ``system`` in its environment; returns its timing record and the
    arrays it wrote (``out``)."""
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(VIBLY_WORKER)
        script = f.name
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "XLA_FLAGS")}
    try:
        done = subprocess.run([python, script, system, str(out), "1" if parallel else "0"],
                              capture_output=True, text=True, env=env, cwd=tempfile.gettempdir())
    finally:
        os.unlink(script)
    if done.returncode != 0:
        raise SystemExit(f"vibly ({python}) failed on {system}:\n{done.stderr[-3000:]}")
    record = json.loads(done.stdout.strip().splitlines()[-1])
    with np.load(out) as z:
        arrays = {k: z[k] for k in z.files}
    return record, arrays


def ours_round(system: str) -> tuple[dict, dict]:
    """One timed run of ours (compiled already): (its summary and CPU seconds, arrays)."""
    from jaxbasin.problems.viability import run_viability

    c0 = _cpu()
    run = run_viability(system)
    return run.summary | {"cpu_s": _cpu() - c0, "load_now": list(os.getloadavg())}, run.arrays


def _cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--systems", default="slip,hovership")
    ap.add_argument("--vibly-python", default=os.environ.get("VIBLY_PYTHON",
                                                             DEFAULT_VIBLY_PYTHON))
    ap.add_argument("--vibly-serial", action="store_true",
                    help="vibly's compute_Q_map with parallel=False (one core)")
    ap.add_argument("--vibly-only", action="store_true",
                    help="run vibly only (with --save-reference: refresh the frozen output)")
    ap.add_argument("--rounds", type=int, default=2,
                    help="timed runs of ours, split before and after vibly's run")
    ap.add_argument("--out", default="runs/vibly")
    ap.add_argument("--save-reference", default=None, metavar="DIR")
    args = ap.parse_args(argv)
    command = "python benchmarks/vibly.py " + " ".join(sys.argv[1:] if argv is None
                                                       else argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    records = {}
    for system in args.systems.split(","):
        rec, ours = {}, []
        if not args.vibly_only:
            from jaxbasin.problems.viability import run_viability

            t0 = time.perf_counter()
            first = run_viability(system)  # compiles
            rec["ours_first_run_s"] = time.perf_counter() - t0
            rec["ours_compile_s"] = first.summary["compile_s"]
            ours += [ours_round(system) for _ in range(args.rounds // 2)]
        load_before = os.getloadavg()
        vrec, varr = run_vibly(system, args.vibly_python, not args.vibly_serial,
                               out / f"vibly_{system}.npz")
        vrec |= {"transitions_per_s": vrec["pairs"] / vrec["compute_Q_map_s"],
                 "transitions_per_cpu_s": vrec["pairs"] / vrec["compute_Q_map_cpu_s"],
                 "load_before": list(load_before), "load_after": list(os.getloadavg())}
        rec["vibly"] = vrec
        if args.save_reference:
            ref = Path(args.save_reference)
            ref.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(ref / f"vibly_{system}.npz", **varr)
            (ref / f"vibly_{system}.json").write_text(json.dumps({
                "made_by": command,
                "vibly": "github:sheim/vibly at 73d5c15, models/hovership.py's ceiling "
                         "event returning x[0] - CEILING (the NumPy >= 2.4 fix)",
                "demo": f"demos/computeQ_{system}.py (parameters, grids, compute_QV call)",
                **vrec}, indent=2) + "\n")
        if not args.vibly_only:
            from jaxbasin.problems.viability import compare_kernels

            ours += [ours_round(system) for _ in range(args.rounds - args.rounds // 2)]
            summaries = [o[0] for o in ours]
            best = max(summaries, key=lambda x: x["transitions_per_s"])
            rec["ours"] = {
                "transitions_per_s": best["transitions_per_s"],
                "transitions_per_cpu_s": max(x["pairs"] / x["cpu_s"] for x in summaries),
                "rounds": [{k: x[k] for k in ("map_s", "transitions_per_s", "cpu_s",
                                              "load_now")} for x in summaries],
                "kernel_states": best["kernel_states"], "pairs": best["pairs"],
                "conventions": best["conventions"], "settings": best["settings"]}
            rec["ratio"] = best["transitions_per_s"] / vrec["transitions_per_s"]
            rec["ratio_cpu"] = rec["ours"]["transitions_per_cpu_s"] / \
                vrec["transitions_per_cpu_s"]
            rec["comparison"] = compare_kernels(ours[-1][1], varr)
        records[system] = rec
        print(json.dumps({system: rec}, default=str), flush=True)
    from jaxbasin.core.machine import machine

    (out / "vibly.json").write_text(json.dumps(
        {"command": command, "machine": machine(), "systems": records}, indent=2,
        default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
