"""``jaxbasin learn SYSTEM``: learn a basin by batched Q-learning (thesis §5) and compare it
with the system's reference; a progress line, checkpoints at chunk ends, Ctrl-C to stop
safely and ``--resume`` to continue; ``summary.json`` with the settings and timings."""

from __future__ import annotations

import dataclasses
import signal
import sys

from jaxbasin.core.jsonio import dumps, write_json
from jaxbasin.problems import checkpoint, registry
from jaxbasin.problems.checks import (
    INT32_MAX,
    MIN_ROUNDS,
    check_learn_size,
    horizon_int,
    learn_footprint,
    nonnegative_int,
    positive_int,
    prepare_out,
    seed_int,
    warn,
)


def _check_learn_options(args) -> tuple[int, ...] | None:
    """Refuse options the problem does not use and sizes the engine or the machine cannot
    hold, before anything is built; returns the parsed grid (None: the default)."""
    problem = registry.get(args.system)
    if problem.engine != "q":
        problem.make_setup()  # the error saying how this system is learned
    if args.resume and args.force:
        raise ValueError("--resume continues the checkpoint and --force deletes it: give one")
    if args.no_extras and problem.extras is None:
        with_extras = [p.name for p in registry.problems() if p.extras is not None]
        raise ValueError(f"--no-extras (--no-pd): {args.system} has no extra analyses to skip "
                         f"(problems with extra analyses: {', '.join(with_extras) or 'none'})")
    if args.passive and "passive" not in problem.variants:
        problem.make_setup(passive=True)  # the error naming the problems with a variant
    counts = problem.parse_grid(args.grid)
    if problem.check is not None:
        problem.check({"grid": counts, "passive": args.passive, "batch": args.batch,
                       "horizon": args.horizon, "episodes": args.episodes})
    if problem.footprint is not None:
        shown = args.grid if counts is not None else "(default)"
        grid = counts or problem.default_grid
        footprint = learn_footprint(problem, grid, args.passive)
        # the problem's default batch is small (its slots are not what fills memory)
        check_learn_size("--grid", shown, grid, footprint, args.batch or 1,
                         batch_text=None if args.batch is None else str(args.batch))
    if args.episodes is not None and args.episodes + (args.batch or 1) > INT32_MAX:
        raise ValueError(f"--episodes {args.episodes}: the engine numbers episodes in int32; "
                         f"--episodes plus --batch must stay below 2^31")
    return counts


def make_setup(system: str, *, grid=None, passive=False, batch=None, horizon=None,
               episodes=None):
    """The experiment ``jaxbasin learn`` runs for these options (``Problem.make_setup``)."""
    return registry.get(system, "q").make_setup(grid=grid, passive=passive, batch=batch,
                                                horizon=horizon, episodes=episodes)


class StopAtChunk:
    """While active, Ctrl-C (SIGINT) asks the run to stop at the end of the current chunk,
    once its checkpoint is written, so an interrupted run always ends on a checkpoint; a
    second Ctrl-C interrupts at once. A process that was started with SIGINT ignored (a
    background job of a script, CI runners) keeps ignoring it, as Python itself does."""

    def __enter__(self):
        self.requested = False
        self._previous = signal.getsignal(signal.SIGINT)
        if self._previous is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        if self._previous is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, self._previous)
        return False


class Progress:
    """A one-line progress bar on stderr: episodes, episodes/s, running basin size; also
    writes the checkpoint after every chunk, then stops the run (``KeyboardInterrupt``, which
    ``learn`` turns into an interrupted result) if ``stop`` says Ctrl-C was pressed.

    On a terminal the bar is redrawn in place (``\\r``); elsewhere (a log file, a pipe) it
    prints a plain line every ``LINE_FRACTION`` of the run or ``LINE_SECONDS`` seconds,
    whichever comes first, and at the end. ``seconds`` of the last call is kept (the
    checkpoint writer records it). ``done0`` episodes were done before this run (resume):
    the rate counts this run's episodes only."""

    LINE_FRACTION = 0.05
    LINE_SECONDS = 10.0

    def __init__(self, total, eps, checkpoint=None, stream=None, quiet=False,
                 stop: StopAtChunk | None = None, done0: int = 0):
        self.total, self.eps, self.checkpoint = total, eps, checkpoint
        self.stream = sys.stderr if stream is None else stream
        self.quiet, self.stop, self.done0 = quiet, stop, done0
        self.seconds = 0.0
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self._next_line, self._last_line = 0.0, -self.LINE_SECONDS

    def __call__(self, q, done, seconds, state):
        from jaxbasin.learn.qlearning import basin_size

        self.seconds = seconds
        if self.checkpoint is not None:
            self.checkpoint(state, done)
        if self.stop is not None and self.stop.requested and done < self.total:
            raise KeyboardInterrupt
        if self.quiet:
            return
        frac = done / self.total
        last = done >= self.total
        if not self.tty and not last and frac < self._next_line and \
                seconds - self._last_line < self.LINE_SECONDS:
            return
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        rate = (done - self.done0) / seconds if seconds > 0 else 0.0
        text = (f"[{bar}] {done:,}/{self.total:,} episodes  "
                f"{rate:,.0f} ep/s  basin {basin_size(q, self.eps):,} cells")
        if self.tty:
            self.stream.write("\r" + text + ("\n" if last else ""))
        else:
            self.stream.write(text + "\n")
            self._next_line = (int(frac / self.LINE_FRACTION) + 1) * self.LINE_FRACTION
            self._last_line = seconds
        self.stream.flush()


def _timings(result, seconds_before: float | None, resumed: bool) -> dict:
    """What ``summary.json`` says about time, and what each figure covers: ``seconds`` (=
    ``seconds_total``) and ``episodes_per_s`` all learning of these tables over every run of
    the checkpoint (None where an older jaxbasin did not record it); ``*_this_run`` this
    command's part (0 episodes when a finished run is read out again). Compile time is
    never included."""
    total = None if seconds_before is None else seconds_before + result.seconds
    this = result.episodes_this_call
    return {"seconds": total, "seconds_total": total,
            "episodes_per_s": result.episodes / total if total else None,
            "seconds_this_run": result.seconds, "episodes_this_run": this,
            "episodes_per_s_this_run": this / result.seconds if this and result.seconds > 0
            else None,
            "resumed": resumed}


def _timing_line(summary: dict) -> str:
    """'N episodes in S s (R episodes/s, compile C s)', with this run's part after a resume."""
    def rate(v):
        return "-" if v is None else f"{v:,.0f}"

    total = summary["seconds"]
    text = (f"{summary['episodes']:,} episodes in "
            f"{'(unrecorded)' if total is None else f'{total:.1f}'} s "
            f"({rate(summary['episodes_per_s'])} episodes/s, compile "
            f"{summary['compile_seconds']:.1f} s)")
    if summary["resumed"]:
        text += (f", of them {summary['episodes_this_run']:,} in this run "
                 f"({summary['seconds_this_run']:.1f} s)")
    return text


def _read_out(exp, problem, out, extras: bool, quiet: bool) -> dict:
    """The steps after the progress bar, each announced by a line on stderr (unless
    ``quiet``) and timed: the verified read-out (greedy rollouts from every slice point,
    ``jaxbasin.basins.verified``; minutes on a large slice), then the arrays, figures and
    extra analyses (``write_outputs``). Returns {"verified": s, "outputs": s, "summary":
    the summary}; the seconds (wall clock) go into summary.json's
    ``after_learning_seconds``."""
    import time

    from jaxbasin.basins.basin import compare_masks
    from jaxbasin.problems.outputs import write_outputs
    from jaxbasin.problems.setup import read_verified

    def say(text):
        if not quiet:
            print(text, file=sys.stderr, flush=True)

    setup = exp.setup
    points = len(setup.slice_states)
    horizon = setup.verify_horizon or setup.cfg.horizon
    say(f"reading out the verified basin: greedy rollouts from {points:,} slice points, up to "
        f"{horizon:,} decisions each ...")
    t0 = time.perf_counter()
    exp.verified = read_verified(setup, exp.result.q)
    exp.verified_comparison = compare_masks(exp.verified, setup.reference)
    t1 = time.perf_counter()
    say(f"verified read-out done in {t1 - t0:.1f} s; writing the tables, figures"
        f"{' and extra analyses' if extras and problem.extras is not None else ''} ...")
    summary = write_outputs(exp, problem, out, extras=extras)
    t2 = time.perf_counter()
    say(f"written in {t2 - t1:.1f} s")
    return {"verified": t1 - t0, "outputs": t2 - t1, "summary": summary}


def cmd_learn(args) -> int:
    from jaxbasin.problems.setup import run_experiment

    counts = _check_learn_options(args)  # before anything is built or allocated
    lead = True
    if args.num_processes > 1 or args.coordinator:
        from jaxbasin.learn.distributed import init_distributed

        if not args.coordinator:
            raise ValueError("--num-processes needs --coordinator HOST:PORT")
        if not 0 <= args.process_id < args.num_processes:
            raise ValueError(f"--process-id must be in 0..{args.num_processes - 1} (one per "
                             f"process of --num-processes {args.num_processes}), got "
                             f"{args.process_id}")
        init_distributed(args.coordinator, args.num_processes, args.process_id)
        import jax

        lead = jax.process_index() == 0
        if args.devices is None:
            args.devices = len(jax.devices())
    if args.devices is None:
        args.devices = 1
    out = prepare_out(args.out or f"runs/{args.system}{'-passive' if args.passive else ''}")
    meta = None
    if args.resume:
        meta = checkpoint.read_meta(out)
    elif checkpoint.has_checkpoint(out) and not args.force:
        checkpoint.refuse_overwrite(out)
    episodes = args.episodes
    if meta is not None:
        run_episodes = int(meta.get("episodes", meta["settings"].get("episodes", 0))) or None
        if episodes is None:  # --resume alone: the checkpoint's run
            episodes = run_episodes
        elif run_episodes is not None and episodes < run_episodes:
            raise ValueError(
                f"--resume --episodes {episodes}: the checkpoint in {out} is of a run of "
                f"{run_episodes:,} episodes ({int(meta['episodes_done']):,} done), and a run "
                f"cannot be shortened; give --episodes {run_episodes:,} or more (or leave it "
                "out), or --force to start afresh")
    setup = make_setup(args.system, grid=counts, passive=args.passive, batch=args.batch,
                       horizon=args.horizon, episodes=episodes)
    episodes = setup.episodes
    # name --batch only where the user gave it
    batch_name = "--batch" if args.batch is not None else "the default batch"
    if setup.cfg.batch > episodes:
        warn(f"{batch_name} {setup.cfg.batch} is more than the {episodes:,} episodes: using "
             f"batch {episodes:,}")
        setup = dataclasses.replace(setup, cfg=dataclasses.replace(setup.cfg, batch=episodes))
    rounds = episodes / setup.cfg.batch
    if rounds < MIN_ROUNDS:
        warn(f"{batch_name} {setup.cfg.batch:,} is large against the {episodes:,} episodes: "
             f"{rounds:.3g} rounds (episodes / batch), fewer than {MIN_ROUNDS}; every slot "
             "of a round reads the tables as they were when it started, so the basin comes "
             f"out too small (try --batch {max(1, episodes // (4 * MIN_ROUNDS)):,} or more "
             "--episodes)")
    settings = {**setup.settings(), "episodes": episodes}
    state, seconds_before, done_before = None, 0.0, 0
    if meta is not None:
        checkpoint.check_meta(out, meta, settings, args.seed)
        expected = (setup.cfg.n_tables, setup.task.n_cells, setup.task.n_actions)
        state = checkpoint.load_state(out, meta, setup.task, expected, setup.cfg.batch)
        try:
            state = state.extended(setup.task, setup.cfg, args.seed, episodes)
        except ValueError as err:
            raise ValueError(f"--resume --episodes {episodes}: {err}") from None
        seconds_before = meta.get("seconds_total")  # None: written by an older jaxbasin
        done_before = int(meta["episodes_done"])
    elif args.force and lead:
        checkpoint.discard(out)
    # In a multi-process run every process learns; process 0 alone reports and writes.
    with StopAtChunk() as stop:
        progress = Progress(episodes, setup.cfg.eps, quiet=args.json or not lead, stop=stop,
                            done0=done_before)

        def save(st, done):
            total = None if seconds_before is None else seconds_before + progress.seconds
            checkpoint.save(out, settings, args.seed, st, done, episodes, total)

        progress.checkpoint = save if lead else None
        exp = run_experiment(setup, episodes, seed=args.seed, state=state,
                             on_chunk=progress, devices=args.devices, verify=False)
    result = exp.result
    if not lead:
        return 0
    if result.interrupted:
        print(f"\ninterrupted after {result.episodes:,} episodes; the checkpoint in {out} "
              "keeps them: rerun with --resume to continue", file=sys.stderr)
        return 130
    after = _read_out(exp, registry.get(args.system), out, extras=not args.no_extras,
                      quiet=args.json)
    summary = {**after.pop("summary"), **_timings(result, seconds_before, meta is not None),
               "after_learning_seconds": after}
    write_json(out / "summary.json", summary)  # strict JSON: NaN and inf become null
    if args.json:
        print(dumps(summary))
    else:
        print(f"{_timing_line(summary)}; basin {summary['basin_cells']:,} cells; "
              f"vs {setup.reference_name}: IoU {summary['iou']:.3f}, precision "
              f"{summary['precision']:.3f}, recall {summary['recall']:.3f}; verified basin "
              f"(greedy rollouts): IoU {summary['verified']['iou']:.3f}, precision "
              f"{summary['verified']['precision']:.3f}, recall "
              f"{summary['verified']['recall']:.3f}\nwrote {out}/")
    return 0


def add_learn_parser(sub) -> None:
    """Register ``jaxbasin learn`` on the main parser's ``add_subparsers()`` object."""
    p = sub.add_parser("learn", help="learn a basin by batched Q-learning and check it")
    p.add_argument("system", help="a problem learned by Q-learning (jaxbasin systems lists "
                                  "them)")
    p.add_argument("--episodes", type=positive_int,
                   help="episodes (default: the thesis's numbers; with --resume alone the "
                        "checkpoint's, a larger number extends the run)")
    p.add_argument("--batch", type=positive_int,
                   help=f"episodes per vmapped batch (a warning below {MIN_ROUNDS} rounds, "
                        "i.e. batch above episodes / 16)")
    p.add_argument("--grid", help="a named grid of the problem (e.g. 'thesis') or cells per "
                                  "axis, e.g. 48,48,34,34")
    p.add_argument("--passive", action="store_true", help="no control (one action: 0)")
    p.add_argument("--horizon", type=horizon_int,
                   help="decisions per episode (default: the problem's)")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="integer in [0, 2^63) fixing the initial tables and every episode "
                        "(default 0)")
    p.add_argument("--out", help="output folder (default runs/SYSTEM)")
    p.add_argument("--resume", action="store_true",
                   help="continue the checkpoint in --out (same options; a larger "
                        "--episodes extends a finished run)")
    p.add_argument("--force", action="store_true",
                   help="delete a checkpoint in --out and start afresh (without --resume or "
                        "--force a run into a folder holding one stops)")
    p.add_argument("--no-extras", "--no-pd", dest="no_extras", action="store_true",
                   help="skip the problem's extra analyses (Problem.extras; problems with "
                        "some: "
                        f"{', '.join(p.name for p in registry.problems() if p.extras) or 'none'})")
    p.add_argument("--devices", type=positive_int, default=None,
                   help="split the slots across D devices (CPU: one per core; default 1, or "
                        "every device of every process with --num-processes)")
    p.add_argument("--coordinator", help="HOST:PORT of process 0 (multi-process run)")
    p.add_argument("--num-processes", type=positive_int, default=1,
                   help="processes in the run")
    p.add_argument("--process-id", type=nonnegative_int, default=0,
                   help="this process, 0..P-1")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    p.set_defaults(func=cmd_learn)
