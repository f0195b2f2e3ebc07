"""Problems and their plans: everything the command line, sweeps, benchmarks, simulations
and the reproduction report know about a system lives in one ``Problem`` (docs/tasks.md,
"Adding a system"; docs/architecture.md).

A problem file (``jaxbasin/systems/<system>/problem.py`` for the built-in ones, or any
Python file of yours) builds a ``Problem`` and registers it
(``jaxbasin.problems.registry.register``). Every command finds its systems through the plan
it needs, and through nothing else: ``learn`` through ``setup``, ``sweep`` through
``sweep``, ``bench`` through ``bench``; ``simulate``, ``gait``, ``transitions``,
``connect`` and ``balance`` through the plans of those names; ``reproduce`` through
``reproductions``. A problem without a plan is simply not offered by that command.

A Q-learning problem's ``setup(grid=None, passive=False, batch=None, horizon=None,
episodes=None)`` returns a ``jaxbasin.problems.setup.Setup`` (task, learning
configuration, slice, reference); ``None`` arguments mean the problem's defaults.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

ENGINES = ("q", "m", "simulate")
#: The plans a problem may declare, by the command that uses them (``jaxbasin systems``
#: prints this table); ``learn`` is the problem's ``setup``.
PLAN_COMMANDS = ("learn", "sweep", "bench", "simulate", "gait", "transitions", "connect",
                 "balance", "viability", "reproduce")


@dataclass(frozen=True)
class Option:
    """One command-line option of a plan, as data: ``flags`` (``("--dt",)``) and the
    keyword arguments of ``argparse.ArgumentParser.add_argument`` (type, default, help,
    choices, action, metavar, ...)."""

    flags: tuple[str, ...]
    kwargs: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CommandPlan:
    """How one command (``simulate``, ``gait``, ``transitions``, ``connect``) runs a
    problem: ``run(problem, args) -> exit code`` with ``args`` the parsed options
    (``argparse.Namespace``: the plan's ``options`` plus the command's own), ``help`` the
    system's line in the command's help, ``options`` its command-line options
    (``Option``), ``summary`` one line for ``jaxbasin systems``."""

    run: Callable
    help: str = ""
    options: tuple[Option, ...] = ()
    summary: str = ""


@dataclass(frozen=True)
class SweepPlan:
    """How ``jaxbasin sweep`` scales a problem's grid (thesis §7.2, first open question).

    counts(n): cells per axis of the run with n cells on the first axis (default n on every
    axis); start_cells(counts): cells of the region episodes start in (episodes =
    episodes_per_cell × start_cells; default all cells); cell_size(n): a cell's width along
    the first axis (default 1/n, the fraction of the axis); setup(counts, batch): the setup
    of one run (default the problem's setup on that grid; batch None: its default batch);
    grids, episodes_per_cell: defaults."""

    counts: Callable | None = None
    start_cells: Callable | None = None
    cell_size: Callable | None = None
    setup: Callable | None = None
    grids: tuple[int, ...] = (12, 24, 48)
    episodes_per_cell: int = 200


@dataclass(frozen=True)
class BenchPlan:
    """How ``jaxbasin bench`` measures a problem.

    setup(batch, horizon=None, **options): the benchmarked setup (options named in
    ``options``, e.g. the walker's slope); batches, episodes: defaults; baselines of the
    same problem, None for none: numpy(setup, episodes, seed=, compact=) (hand-vectorized
    NumPy at the setup's batch: ``jaxbasin.baselines.numpy_q`` with the system's
    ``NumpyTwin``) and scipy(setup, episodes, seed=) (one episode at a time:
    ``jaxbasin.baselines.scipy_episodes`` with its ``ScipyTwin``), each returning a dict
    with ``episodes_per_s``, ``episodes``, ``seconds``, ``batch``, ``decisions``;
    numba(setup, episodes, seed=): the engine's algorithm compiled by numba
    (``jaxbasin.baselines.numba_q`` with the system's ``NumbaTwin``; run only where numba
    is installed), same dict;
    scipy_episodes: episodes of the scipy baseline; runner(batches, devices, repeats,
    name=, episodes=, baselines=, horizon=, seed=, **options) -> record (``name``: the
    problem's, for the record and its messages): a benchmark of its own
    in place of the Q engine's (e.g. the multi-surface ball's M-tables; ``setup`` is then
    unused); options: the plan's own options, each an ``Option`` (its command-line flag,
    ``jaxbasin bench --slope``; the keyword is the flag's name, '-' as '_') or a bare
    keyword (no flag); default: benchmarked when ``jaxbasin bench`` is given no system."""

    setup: Callable | None = None
    batches: tuple[int, ...] = (4096,)
    episodes: int = 1 << 18
    numpy: Callable | None = None
    scipy: Callable | None = None
    scipy_episodes: int = 200
    options: tuple[Option | str, ...] = ()
    runner: Callable | None = None
    default: bool = False
    numba: Callable | None = None


@dataclass(frozen=True)
class Problem:
    """A system as the library's tools see it.

    Args:
      name: the command-line name (``jaxbasin learn NAME``).
      description: one line for ``jaxbasin systems``.
      system: the system class; ``system()`` gives the defaults ``jaxbasin systems`` lists.
      engine: "q" (``learn``, ``sweep``), "m" (M-tables: ``connect``) or "simulate" (a
        system listed by ``jaxbasin systems`` with no learning task of its own).
      setup: Q problems: the setup builder (module docstring).
      grid_axes: names of the grid's axes (``--grid N1,N2,...`` gives one count each).
      default_grid: the default counts (a named grid may be given as ``--grid NAME`` if
        ``named_grids`` has it).
      variants: learn options the problem supports ("passive": no control).
      sweep, bench: ``SweepPlan`` / ``BenchPlan`` (None: not swept / benchmarked).
      footprint(counts, passive) -> (tables, actions, read-out points, bytes per point):
        sizes for the memory check before anything is built (None: checked after building).
      check(options): raises ``ValueError`` for option values the problem refuses (options
        is a dict: grid, passive, batch, horizon, episodes).
      extras(experiment, out) -> (summary entries, figure paths): analyses run after
        learning, skipped by ``--no-extras``.
      figures(experiment, out) -> figure paths: the problem's own figures (None: the basin
        on the slice and the learning curve).
      labels: axis labels for the slice axes.
      simulate, gait, transitions, connect: ``CommandPlan`` of that command (None: the
        command does not offer the system).
      balance: ``jaxbasin.problems.balance.BalancePlan`` (contact-mode subtasks, §6.3).
      viability: ``jaxbasin.problems.viability.ViabilityPlan`` (viability kernels of a
        one-step map on a grid, as vibly computes them; docs/viability.md).
      reproductions: ``jaxbasin.problems.reproduce.Reproduction`` entries of
        ``jaxbasin reproduce`` (run in the problems' order, then in the order given).
      order: where ``jaxbasin systems`` and every list of systems puts the problem
        (ascending; ties by name).
    """

    name: str
    description: str
    system: type
    engine: str = "q"
    setup: Callable | None = None
    grid_axes: tuple[str, ...] = ()
    default_grid: tuple[int, ...] = ()
    named_grids: dict = field(default_factory=dict)
    variants: tuple[str, ...] = ()
    sweep: SweepPlan | None = None
    bench: BenchPlan | None = None
    footprint: Callable | None = None
    check: Callable | None = None
    extras: Callable | None = None
    figures: Callable | None = None
    labels: dict = field(default_factory=dict)
    simulate: CommandPlan | None = None
    gait: CommandPlan | None = None
    transitions: CommandPlan | None = None
    connect: CommandPlan | None = None
    balance: Any = None
    viability: CommandPlan | None = None
    reproductions: tuple = ()
    order: int = 1000

    def plan(self, command: str):
        """The plan ``command`` uses (None if the problem has none); ``learn``: the setup
        builder, ``reproduce``: the entries (None if there are none)."""
        if command not in PLAN_COMMANDS:
            raise ValueError(f"unknown command {command!r}; plans exist for "
                             f"{', '.join(PLAN_COMMANDS)}")
        if command == "learn":
            return self.setup if self.engine == "q" else None
        if command == "reproduce":
            return self.reproductions or None
        return getattr(self, command)

    def __post_init__(self):
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {self.engine!r}")
        if not self.name or not isinstance(self.name, str) or " " in self.name:
            raise ValueError(f"name must be a non-empty word, got {self.name!r}")
        if self.engine == "q" and self.setup is None:
            raise ValueError(f"problem {self.name!r}: a Q-learning problem needs setup(...)")
        if self.engine == "q" and len(self.default_grid) != len(self.grid_axes):
            raise ValueError(f"problem {self.name!r}: default_grid {self.default_grid} must "
                             f"give one count per grid axis {self.grid_axes}")

    def parse_grid(self, text: str | None) -> tuple[int, ...] | None:
        """Counts from ``--grid`` text (None: the default): a named grid or N1,N2,..."""
        if text is None:
            return None
        if text in self.named_grids:
            return tuple(self.named_grids[text])
        try:
            counts = tuple(int(v) for v in text.split(","))
        except ValueError:
            named = "".join(f"'{n}' or " for n in self.named_grids)
            from jaxbasin.problems import registry

            owners = [p.name for p in registry.problems() if text in p.named_grids]
            whose = f" ({text!r} is a grid of {', '.join(owners)})" if owners else ""
            raise ValueError(f"--grid {text}: {self.name} takes {named}cell counts like "
                             f"{','.join(str(c) for c in self.default_grid)}{whose}") \
                from None
        need = len(self.grid_axes)
        if len(counts) != need or min(counts) < 1:
            raise ValueError(f"--grid for {self.name} needs {need} positive counts "
                             f"({', '.join(self.grid_axes)}), got {text!r}")
        return counts

    def make_setup(self, *, grid=None, passive=False, batch=None, horizon=None,
                   episodes=None):
        """The setup ``jaxbasin learn`` runs for these options (None: defaults)."""
        from jaxbasin.problems import registry

        if self.engine != "q":
            how = ("is learned with M-tables (jaxbasin connect)" if self.engine == "m" else
                   "has no learning task (jaxbasin simulate)")
            raise ValueError(f"{self.name!r} {how}; jaxbasin learn knows: "
                             f"{', '.join(registry.names('q'))}")
        if passive and "passive" not in self.variants:
            with_passive = [p.name for p in registry.problems() if "passive" in p.variants]
            raise ValueError(f"--passive: {self.name} has no passive variant; --passive is "
                             f"for {' and '.join(with_passive)}")
        options = {"grid": grid, "passive": passive, "batch": batch, "horizon": horizon,
                   "episodes": episodes}
        if self.check is not None:
            self.check(options)
        kw = {k: v for k, v in options.items() if v is not None and v is not False}
        return self.setup(**kw)


#: Bytes of a read-out point beyond its coordinates: its mask, value and cell index.
READOUT_POINT_OVERHEAD = 16


def readout_point_bytes(coordinates: int, copies: int, itemsize: int = 8) -> int:
    """What one read-out point costs in memory, for ``Problem.footprint``: ``copies``
    arrays of its ``coordinates`` values of ``itemsize`` bytes (float64 by default: the
    slice state, the reference's mesh and their working copies) plus its mask, value and
    cell index (``READOUT_POINT_OVERHEAD``)."""
    return coordinates * itemsize * copies + READOUT_POINT_OVERHEAD
