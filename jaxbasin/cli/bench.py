"""``jaxbasin bench``: learning throughput with baselines measured in the same run.

    jaxbasin bench [SYSTEM ...] [--batch B ...] [--devices D] [--json]

A thin layer over ``jaxbasin.problems.bench.bench_system``. ``--json`` prints a list with one object
per system: {"system", "episodes_per_s", "baselines": {"scipy_per_episode",
"numpy_vectorized"}, "ratios", "devices", "batch", "slope", "interval", "substeps",
"horizon", ...}. For ``multi-surface-ball`` (the M-table learner on connect's subtask M2->3)
the baselines are {"numpy_bitset"} and slope, interval and substeps are null.
"""

from __future__ import annotations

from jaxbasin.core.jsonio import dumps
from jaxbasin.problems.checks import (
    finite_float,
    flight_name,
    horizon_int,
    positive_float,
    positive_int,
)

#: ``--flight`` (and ``connect --transition``) values; 'closed_form' is accepted too.
FLIGHTS = ("integrator", "closed-form")


def add_bench_parser(subparsers) -> None:
    """Register the ``bench`` command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "bench", help="measure learning episodes/s against NumPy and scipy baselines")
    p.add_argument("systems", nargs="*", metavar="SYSTEM",
                   help="one or more problems with a benchmark plan (compass-walker, cubic, "
                        "gridworld, multi-surface-ball, ...; default compass-walker)")
    p.add_argument("--batch", type=positive_int, nargs="+", metavar="B",
                   help="batch size(s) (default: the problem's; 65536 for the compass "
                        "walker, 4096 for multi-surface-ball)")
    p.add_argument("--devices", type=positive_int, default=1,
                   help="JAX devices to split each batch over (on a CPU one per core; "
                        "XLA_FLAGS=--xla_force_host_platform_device_count=D is set for you)")
    p.add_argument("--repeats", type=positive_int, default=3,
                   help="timed runs per batch (median)")
    p.add_argument("--episodes", type=positive_int,
                   help="episodes per timed JAX run (the NumPy runs learn as many); "
                        "compass-contact, four-link, seven-link: decisions per run")
    p.add_argument("--scipy-episodes", type=positive_int,
                   help="episodes of the scipy baseline (compass-walker, cubic)")
    p.add_argument("--no-baselines", action="store_true", help="measure the JAX engine only")
    p.add_argument("--slope", type=finite_float, default=None,
                   help="compass-walker slope (rad; default 0.009)")
    p.add_argument("--interval", type=positive_float, default=None,
                   help="compass-walker decision interval (τ; default 0.3132 = 0.1 s)")
    p.add_argument("--substeps", type=positive_int, default=None,
                   help="compass-walker RK4 substeps per decision (default 4)")
    p.add_argument("--horizon", type=horizon_int,
                   help="decisions per episode (default 10 / 20; multi-surface-ball: 1)")
    p.add_argument("--flight", type=flight_name, choices=FLIGHTS, default=None,
                   help="multi-surface-ball flights, on both sides: the hybrid integrator "
                        "(default, as connect) or the exact apex map, closed-form (times the "
                        "M-table logic alone; closed_form is accepted too)")
    p.add_argument("--sweeps", type=positive_int, default=None,
                   help="two-carts: Gauss-Seidel sweeps per Moreau step (default 50); "
                        "--episodes is then the steps per run (default 1000)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=cmd_bench)


#: The bench options a problem declares in ``BenchPlan.options``.
PLAN_OPTIONS = ("slope", "interval", "substeps", "flight", "sweeps")


def _users(option: str) -> list[str]:
    """The benchmarked problems that use ``option`` (a plan option, or scipy_episodes)."""
    from jaxbasin.problems.bench import bench_plan, bench_systems

    if option == "scipy_episodes":
        return [n for n in bench_systems() if bench_plan(n).scipy is not None]
    return [n for n in bench_systems() if option in bench_plan(n).options]


def check_bench_args(args) -> list[str]:
    """The systems to benchmark, after refusing options none of them uses and sizes this
    machine cannot hold (ValueError naming the option)."""
    from jaxbasin.problems.bench import bench_plan
    from jaxbasin.problems.checks import INT32_MAX, SLOT_BYTES, check_bytes

    systems = args.systems or ["compass-walker"]
    for name in systems:
        bench_plan(name)  # the error naming the benchmarked problems
    for option in (*PLAN_OPTIONS, "scipy_episodes"):
        users = _users(option)
        if getattr(args, option) is not None and not set(users) & set(systems):
            raise ValueError(f"--{option.replace('_', '-')}: only {' and '.join(users)} "
                             f"use it, not {', '.join(systems)}")
    if args.scipy_episodes is not None and args.no_baselines:
        raise ValueError("--scipy-episodes sets a baseline that --no-baselines skips: give "
                         "one of them")
    for name in systems:
        if args.devices > 1 and bench_plan(name).runner is not None:
            raise ValueError(f"--devices {args.devices}: {name}'s M-table learner runs on "
                             "one device")
    for b in args.batch or ():
        if args.episodes is not None and args.episodes + b > INT32_MAX or b > INT32_MAX // 2:
            raise ValueError(f"--batch {b}: the engine numbers episodes in int32; batch and "
                             "episodes must stay below 2^31")
        check_bytes("--batch", str(b), SLOT_BYTES * b, f"a batch of {b:,} slots",
                    f"--batch {max(1, b // 8):,} may fit")
        if b % args.devices:
            raise ValueError(f"--batch {b} must be divisible by --devices {args.devices}")
    if args.episodes is not None and args.episodes > INT32_MAX // 2:
        raise ValueError(f"--episodes {args.episodes}: the engine numbers episodes in int32: "
                         "give fewer than 2^30")
    return systems


def cmd_bench(args) -> int:
    from jaxbasin.problems.bench import bench_system, check_devices

    systems = check_bench_args(args)
    check_devices(args.devices)  # refuse before any measurement
    from jaxbasin.problems.bench import bench_plan

    records = []
    for name in systems:
        options = {k: getattr(args, k) for k in PLAN_OPTIONS
                   if getattr(args, k) is not None and k in bench_plan(name).options}
        if "flight" in options:
            options["flight"] = options["flight"].replace("-", "_")
        rec = bench_system(name, batches=args.batch, devices=args.devices,
                           repeats=args.repeats, episodes=args.episodes,
                           scipy_episodes=args.scipy_episodes,
                           baselines=not args.no_baselines, horizon=args.horizon, **options)
        records.append(rec)
        if not args.json:
            _print_record(rec)
    if args.json:
        print(dumps(records))
    return 0


def _fmt(v, digits=0) -> str:
    return "-" if v is None else f"{v:,.{digits}f}"


def _print_record(rec: dict) -> None:
    if "subtask" in rec:  # an M-table benchmark (bench_mtable)
        _print_mtable_record(rec)
        return
    if rec.get("kind") == "timestepping":
        _print_timestepping_record(rec)
        return
    if rec.get("kind") == "walker":
        _print_walker_record(rec)
        return
    print(f"{rec['system']}: horizon {rec['horizon']}, {rec['substeps']} substeps of "
          f"{rec['interval'] / rec['substeps']:.4g}, {rec['devices']} device(s), "
          f"{rec['machine']['cpus']} CPUs")
    print(f"  {'batch':>8} {'JAX ep/s':>12} {'substeps/s':>14} {'compile s':>9} "
          f"{'NumPy ep/s':>12} {'NumPy full':>12} {'peak RSS +MiB':>13}")
    for r in rec["per_batch"]:
        npv = (r.get("numpy_vectorized") or {}).get("episodes_per_s")
        npf = (r.get("numpy_vectorized_full_horizon") or {}).get("episodes_per_s")
        print(f"  {r['batch']:>8} {_fmt(r['episodes_per_s']):>12} "
              f"{r['substeps_per_s']:>14.3g} {r['compile_seconds']:>9.1f} {_fmt(npv):>12} "
              f"{_fmt(npf):>12} {r['peak_rss_delta_mib']:>13.0f}")
    sc = rec["baselines"]["scipy_per_episode"]
    print(f"  scipy per episode: {_fmt(sc, 1)} episodes/s; ratios: " + ", ".join(
        f"{k} {v:,.1f}x" for k, v in rec["ratios"].items()))


def _print_mtable_record(rec: dict) -> None:
    print(f"{rec['system']}: M-table subtask M{rec['subtask']}, {rec['grid']} height cells, "
          f"horizon {rec['horizon']}, {rec['transition']} flights (dt {rec['dt']:g}), "
          f"{rec['machine']['cpus']} CPUs")
    print(f"  {'batch':>8} {'episodes':>9} {'JAX ep/s':>12} {'compile s':>9} "
          f"{'NumPy ep/s':>12} {'peak RSS +MiB':>13}")
    for r in rec["per_batch"]:
        npb = (r.get("numpy_bitset") or {}).get("episodes_per_s")
        print(f"  {r['batch']:>8} {r['episodes_per_run']:>9} {_fmt(r['episodes_per_s']):>12} "
              f"{r['compile_seconds']:>9.1f} {_fmt(npb):>12} {r['peak_rss_delta_mib']:>13.0f}")
    print("  ratios: " + (", ".join(f"{k} {v:,.2f}x" for k, v in rec["ratios"].items())
                          or "-"))


def _print_timestepping_record(rec: dict) -> None:
    print(f"{rec['system']}: Moreau time-stepper, {rec['steps']} steps of 1 ms, "
          f"{rec['sweeps']} sweeps per step, {rec['machine']['cpus']} CPUs "
          "(instance-steps/s)")
    print(f"  {'batch':>8} {'JAX /s':>12} {'NumPy /s':>12} {'compile s':>9} {'ratio':>7}")
    for r in rec["per_batch"]:
        print(f"  {r['batch']:>8} {r['jax_instance_steps_per_s']:>12.3g} "
              f"{r['numpy_instance_steps_per_s']:>12.3g} {r['jax_compile_s']:>9.1f} "
              f"{r['median_ratio']:>7.2f}")
    print("  ratios: " + ", ".join(f"{k} {v:,.2f}x" for k, v in rec["ratios"].items()))


def _print_walker_record(rec: dict) -> None:
    print(f"{rec['system']}: {rec['decisions']} decisions of {rec['steps_per_decision']} "
          f"Moreau steps, {rec['sweeps']} sweeps per step, {rec['machine']['cpus']} CPUs "
          "(decisions/s; instance-steps/s)")
    print(f"  {'batch':>8} {'JAX dec/s':>10} {'JAX steps/s':>12} {'compile s':>9} "
          f"{'NumPy dec/s':>11} {'ratio':>7}  pairs")
    for r in rec["per_batch"]:
        npd = r.get("numpy_decisions_per_s")
        ratio = r.get("median_ratio")
        print(f"  {r['batch']:>8} {r['jax_decisions_per_s']:>10.4g} "
              f"{r['jax_instance_steps_per_s']:>12.3g} {r['jax_compile_s']:>9.1f} "
              f"{_fmt(npd):>11} {'-' if ratio is None else f'{ratio:.2f}':>7}  "
              f"{r.get('paired_ratios', '')}")
    if rec["ratios"]:
        print("  ratios: " + ", ".join(f"{k} {v:,.2f}x" for k, v in rec["ratios"].items()))
