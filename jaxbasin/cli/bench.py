"""``jaxbasin bench``: learning throughput with baselines measured in the same run.

    jaxbasin bench [SYSTEM ...] [--batch B ...] [--devices D] [PLAN OPTIONS] [--json]

A thin layer over ``jaxbasin.problems.bench.bench_system``: every problem with a
``BenchPlan`` is offered, each plan's own options (``BenchPlan.options``, e.g. a walker's
``--slope``) become options of the command, refused for the systems whose plans lack them.
``--json`` prints a list with one record per system; the text output is chosen by the
record's ``kind``: the Q engine's episodes/s against ``numpy_vectorized`` and
``scipy_per_episode`` ("episodes"), an M-table learner's against a NumPy bitset learner
("mtable"), a time-stepper's instance-steps/s ("timestepping") and a time-stepped decision
task's decisions/s ("decisions", ``decision_record``).
"""

from __future__ import annotations

from jaxbasin.core.jsonio import dumps
from jaxbasin.problems.checks import horizon_int, positive_int
from jaxbasin.problems.problem import Option


def plan_cli_options() -> dict[str, tuple[Option, list[str]]]:
    """The command-line options of the benchmark plans, by keyword: (the ``Option`` of the
    first plan in registry order that declares it, the problems declaring it). Bare-name
    options (no flag) are left out."""
    from jaxbasin.problems import registry
    from jaxbasin.problems.bench import option_name

    found: dict[str, tuple[Option, list[str]]] = {}
    for problem in registry.with_plan("bench"):
        for o in problem.bench.options:
            if isinstance(o, str):
                continue
            entry = found.setdefault(option_name(o), (o, []))
            entry[1].append(problem.name)
    return found


def add_bench_parser(subparsers) -> None:
    """Register the ``bench`` command on an argparse ``subparsers`` object: the command's
    options, then each benchmark plan's (``plan_cli_options``)."""
    from jaxbasin.problems.bench import bench_plan, bench_systems, default_bench_systems

    benched = bench_systems()
    with_scipy = [n for n in benched if bench_plan(n).scipy is not None]
    p = subparsers.add_parser(
        "bench", help="measure learning episodes/s against NumPy and scipy baselines")
    p.add_argument("systems", nargs="*", metavar="SYSTEM",
                   help=f"one or more problems with a benchmark plan: {', '.join(benched)} "
                        f"(default {', '.join(default_bench_systems())})")
    p.add_argument("--batch", "--batches", dest="batch", type=positive_int, nargs="+",
                   metavar="B", help="batch size(s) (default: the problem's)")
    p.add_argument("--devices", type=positive_int, default=1,
                   help="JAX devices to split each batch over (on a CPU one per core; "
                        "XLA_FLAGS=--xla_force_host_platform_device_count=D is set for you)")
    p.add_argument("--repeats", type=positive_int, default=3,
                   help="timed runs per batch (median)")
    p.add_argument("--episodes", type=positive_int,
                   help="episodes per timed JAX run (the NumPy runs learn as many; default: "
                        "the problem's); a time-stepped benchmark: the decisions or steps "
                        "per run")
    p.add_argument("--scipy-episodes", type=positive_int,
                   help=f"episodes of the scipy baseline ({', '.join(with_scipy) or 'none'})")
    p.add_argument("--no-baselines", action="store_true", help="measure the JAX engine only")
    p.add_argument("--horizon", type=horizon_int,
                   help="decisions per episode (default: the problem's)")
    for name, (option, users) in plan_cli_options().items():
        kwargs = {**option.kwargs, "default": None, "dest": name}
        own = option.kwargs.get("help")
        kwargs["help"] = f"{', '.join(users)}: {own}" if own else ", ".join(users)
        p.add_argument(*option.flags, **kwargs)
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=cmd_bench)


def _users(option: str) -> list[str]:
    """The benchmarked problems that use ``option`` (a plan option, or scipy_episodes)."""
    from jaxbasin.problems.bench import bench_plan, bench_systems, plan_option_names

    if option == "scipy_episodes":
        return [n for n in bench_systems() if bench_plan(n).scipy is not None]
    return [n for n in bench_systems() if option in plan_option_names(bench_plan(n))]


def check_bench_args(args) -> list[str]:
    """The systems to benchmark, after refusing options none of them uses and sizes this
    machine cannot hold (ValueError naming the option)."""
    from jaxbasin.problems.bench import bench_plan, default_bench_systems
    from jaxbasin.problems.checks import INT32_MAX, SLOT_BYTES, check_bytes

    systems = args.systems or default_bench_systems()
    for name in systems:
        bench_plan(name)  # the error naming the benchmarked problems
    for option in (*plan_cli_options(), "scipy_episodes"):
        users = _users(option)
        if getattr(args, option) is not None and not set(users) & set(systems):
            raise ValueError(f"--{option.replace('_', '-')}: only {' and '.join(users)} "
                             f"use it, not {', '.join(systems)}")
    if args.scipy_episodes is not None and args.no_baselines:
        raise ValueError("--scipy-episodes sets a baseline that --no-baselines skips: give "
                         "one of them")
    for name in systems:
        if args.devices > 1 and bench_plan(name).runner is not None:
            raise ValueError(f"--devices {args.devices}: {name}'s benchmark runs on one "
                             "device")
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


def plan_options_given(args, plan) -> dict:
    """The options of ``plan`` given on the command line (keyword -> value)."""
    from jaxbasin.problems.bench import plan_option_names

    return {k: getattr(args, k) for k in plan_option_names(plan)
            if getattr(args, k, None) is not None}


def cmd_bench(args) -> int:
    from jaxbasin.problems.bench import bench_plan, bench_system, check_devices

    systems = check_bench_args(args)
    check_devices(args.devices)  # refuse before any measurement
    records = []
    for name in systems:
        rec = bench_system(name, batches=args.batch, devices=args.devices,
                           repeats=args.repeats, episodes=args.episodes,
                           scipy_episodes=args.scipy_episodes,
                           baselines=not args.no_baselines, horizon=args.horizon,
                           **plan_options_given(args, bench_plan(name)))
        records.append(rec)
        if not args.json:
            print_record(rec)
    if args.json:
        print(dumps(records))
    return 0


def _fmt(v, digits=0) -> str:
    return "-" if v is None else f"{v:,.{digits}f}"


def _ratios(rec: dict, digits: int = 2) -> str:
    return ", ".join(f"{k} {v:,.{digits}f}x" for k, v in rec["ratios"].items())


def print_episodes_record(rec: dict) -> None:
    """The Q engine's record (``bench_system``): per batch JAX and NumPy episodes/s."""
    print(f"{rec['system']}: horizon {rec['horizon']}, {rec['substeps']} substeps of "
          f"{rec['interval'] / rec['substeps']:.4g}, {rec['devices']} device(s), "
          f"{rec['machine']['cores']} CPUs")
    print(f"  {'batch':>8} {'JAX ep/s':>12} {'substeps/s':>14} {'compile s':>9} "
          f"{'NumPy ep/s':>12} {'NumPy full':>12} {'numba ep/s':>12} {'peak RSS +MiB':>13}")
    for r in rec["per_batch"]:
        npv = (r.get("numpy_vectorized") or {}).get("episodes_per_s")
        npf = (r.get("numpy_vectorized_full_horizon") or {}).get("episodes_per_s")
        nbv = (r.get("numba") or {}).get("episodes_per_s")
        print(f"  {r['batch']:>8} {_fmt(r['episodes_per_s']):>12} "
              f"{r['substeps_per_s']:>14.3g} {r['compile_seconds']:>9.1f} {_fmt(npv):>12} "
              f"{_fmt(npf):>12} {_fmt(nbv):>12} {r['peak_rss_delta_mib']:>13.0f}")
        if r.get("numba_paired_ratios"):
            pairs = ", ".join(f"{v:.2f}" for v in r["numba_paired_ratios"])
            print(f"  {'':>8} JAX / numba in paired rounds: {pairs} "
                  f"(median {r['numba_median_ratio']:.2f})")
    sc = rec["baselines"]["scipy_per_episode"]
    print(f"  scipy per episode: {_fmt(sc, 1)} episodes/s; ratios: {_ratios(rec, 1)}")


def print_mtable_record(rec: dict) -> None:
    """An M-table learner's record: per batch JAX and NumPy bitset episodes/s."""
    print(f"{rec['system']}: M-table subtask M{rec['subtask']}, {rec['grid']} height cells, "
          f"horizon {rec['horizon']}, {rec['transition']} flights (dt {rec['dt']:g}), "
          f"{rec['machine']['cores']} CPUs")
    print(f"  {'batch':>8} {'episodes':>9} {'JAX ep/s':>12} {'compile s':>9} "
          f"{'NumPy ep/s':>12} {'peak RSS +MiB':>13}")
    for r in rec["per_batch"]:
        npb = (r.get("numpy_bitset") or {}).get("episodes_per_s")
        print(f"  {r['batch']:>8} {r['episodes_per_run']:>9} {_fmt(r['episodes_per_s']):>12} "
              f"{r['compile_seconds']:>9.1f} {_fmt(npb):>12} {r['peak_rss_delta_mib']:>13.0f}")
        if r.get("paired_ratios"):
            pairs = ", ".join(f"{v:.2f}" for v in r["paired_ratios"])
            print(f"  {'':>8} JAX / NumPy in paired rounds: {pairs} (median "
                  f"{r['median_ratio']:.2f})")
    print("  ratios: " + (_ratios(rec) or "-"))


def print_timestepping_record(rec: dict) -> None:
    """A time-stepper's record: per batch JAX and NumPy twin instance-steps/s."""
    step = f" of {rec['dt'] * 1e3:g} ms" if rec.get("dt") is not None else ""
    print(f"{rec['system']}: Moreau time-stepper, {rec['steps']} steps{step}, "
          f"{rec['sweeps']} sweeps per step, {rec['machine']['cores']} CPUs "
          "(instance-steps/s)")
    print(f"  {'batch':>8} {'JAX /s':>12} {'NumPy /s':>12} {'compile s':>9} {'ratio':>7}")
    for r in rec["per_batch"]:
        print(f"  {r['batch']:>8} {r['jax_instance_steps_per_s']:>12.3g} "
              f"{r['numpy_instance_steps_per_s']:>12.3g} {r['jax_compile_s']:>9.1f} "
              f"{r['median_ratio']:>7.2f}")
    print("  ratios: " + _ratios(rec))


def print_decision_record(rec: dict) -> None:
    """A time-stepped decision task's record (``decision_record``): per batch JAX
    decisions/s and instance-steps/s, with a NumPy twin's where the problem has one."""
    print(f"{rec['system']}: {rec['decisions']} decisions of {rec['steps_per_decision']} "
          f"Moreau steps, {rec['sweeps']} sweeps per step, {rec['machine']['cores']} CPUs "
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
        print("  ratios: " + _ratios(rec))


#: The text output of a record, by its ``kind``.
PRINTERS = {"episodes": print_episodes_record, "mtable": print_mtable_record,
            "timestepping": print_timestepping_record, "decisions": print_decision_record}


def print_record(rec: dict) -> None:
    """Print ``rec`` as text by its ``kind`` (``PRINTERS``; no kind: the Q engine's)."""
    PRINTERS.get(rec.get("kind", "episodes"), print_episodes_record)(rec)
