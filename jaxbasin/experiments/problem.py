"""Problems and their registry: everything the command line, sweeps, benchmarks and plots
know about a system lives in one ``Problem`` (docs/tasks.md, "Adding a system").

A problem file (``jaxbasin/experiments/<system>.py`` for the built-in ones, or any Python
file of yours) builds a ``Problem`` and calls ``register``. ``jaxbasin learn NAME``,
``sweep NAME``, ``bench NAME`` and ``systems`` then find it; no other file names a system.
Problem files outside the package are loaded with ``load_problem_files`` (the CLI's
``--problems FILE`` option, or the ``JAXBASIN_PROBLEMS`` environment variable: paths
separated by ``os.pathsep``).

A Q-learning problem's ``setup(grid=None, passive=False, batch=None, horizon=None,
episodes=None)`` returns a ``jaxbasin.experiments.basins.Setup`` (task, learning
configuration, slice, reference); ``None`` arguments mean the problem's defaults.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ENGINES = ("q", "m", "simulate")
ENV_VAR = "JAXBASIN_PROBLEMS"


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
    NumPy at the setup's batch, ``jaxbasin.baselines.numpy_q``) and scipy(setup, episodes,
    seed=) (one episode at a time, ``jaxbasin.baselines.scipy_episodes``), each returning a
    dict with ``episodes_per_s``, ``episodes``, ``seconds``, ``batch``, ``decisions``;
    scipy_episodes: episodes of the scipy baseline; runner(batches, devices, repeats,
    episodes=, baselines=, horizon=, seed=, **options) -> record: a benchmark of its own
    in place of the Q engine's (the multi-surface ball's M-tables, ``bench.bench_mtable``;
    ``setup`` is then unused)."""

    setup: Callable | None = None
    batches: tuple[int, ...] = (4096,)
    episodes: int = 1 << 18
    numpy: Callable | None = None
    scipy: Callable | None = None
    scipy_episodes: int = 200
    options: tuple[str, ...] = ()
    runner: Callable | None = None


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
            owners = [p.name for p in PROBLEMS.values() if text in p.named_grids]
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
        if self.engine != "q":
            how = ("is learned with M-tables (jaxbasin connect)" if self.engine == "m" else
                   "has no learning task (jaxbasin simulate)")
            raise ValueError(f"{self.name!r} {how}; jaxbasin learn knows: "
                             f"{', '.join(names('q'))}")
        if passive and "passive" not in self.variants:
            with_passive = [p.name for p in PROBLEMS.values() if "passive" in p.variants]
            raise ValueError(f"--passive: {self.name} has no passive variant; --passive is "
                             f"for {' and '.join(with_passive)}")
        options = {"grid": grid, "passive": passive, "batch": batch, "horizon": horizon,
                   "episodes": episodes}
        if self.check is not None:
            self.check(options)
        kw = {k: v for k, v in options.items() if v is not None and v is not False}
        return self.setup(**kw)


#: The registered problems by name (built-in ones are registered on first use).
PROBLEMS: dict[str, Problem] = {}
# modules, in the order ``jaxbasin systems`` lists them
_BUILTIN = ("gridworld", "cubic", "compass_walker", "bouncing_ball", "multi_surface",
            "two_carts", "push_recovery", "compass_contact")
_ORDER = ("gridworld", "cubic", "compass-walker", "bouncing-ball", "multi-surface-ball",
          "two-carts", "compass-contact", "four-link", "seven-link")


def add_unique(registry: dict, name: str, item, kind: type, replace: bool = False):
    """``registry[name] = item`` unless another item holds the name (``replace`` redefines
    it); ``item`` must be a ``kind``. Returns ``item``. The problem registry and
    ``jaxbasin reproduce``'s share it."""
    if not isinstance(item, kind):
        raise ValueError(f"register takes a {kind.__name__}, got {type(item).__name__}")
    if name in registry and not replace and registry[name] is not item:
        raise ValueError(f"a {kind.__name__.lower()} named {name!r} is already registered "
                         "(register(..., replace=True) redefines it)")
    registry[name] = item
    return item


def register(problem: Problem, replace: bool = False) -> Problem:
    """Add ``problem`` to the registry (``replace`` to redefine a name); returns it."""
    return add_unique(PROBLEMS, getattr(problem, "name", None), problem, Problem, replace)


def _load_builtins() -> None:
    for module in _BUILTIN:
        importlib.import_module(f"jaxbasin.experiments.{module}")


def problems(engine: str | None = None) -> list[Problem]:
    """The registered problems (built-in ones first), optionally of one engine."""
    _load_builtins()
    load_problem_files(os.environ.get(ENV_VAR, ""))
    ordered = sorted(PROBLEMS.values(), key=lambda p: _ORDER.index(p.name) if p.name in _ORDER
                     else len(_ORDER))  # stable: other problems in registration order
    return [p for p in ordered if engine is None or p.engine == engine]


def names(engine: str | None = None) -> list[str]:
    return [p.name for p in problems(engine)]


def get(name: str, engine: str | None = None) -> Problem:
    """The problem called ``name`` (ValueError naming the known ones otherwise)."""
    known = {p.name: p for p in problems()}
    if name not in known:
        listed = names(engine)
        raise ValueError(f"unknown system {name!r}; known systems: {', '.join(listed)}")
    return known[name]


_LOADED: set[str] = set()


def load_problem_files(paths) -> None:
    """Import problem files (paths, or one string of paths separated by ``os.pathsep`` or
    commas); each registers its problems. A file is loaded once per process."""
    if isinstance(paths, str):
        paths = [p for chunk in paths.split(os.pathsep) for p in chunk.split(",")]
    for raw in paths:
        raw = raw.strip()
        if not raw:
            continue
        path = Path(raw).expanduser().resolve()
        if str(path) in _LOADED:
            continue
        if not path.is_file():
            raise ValueError(f"problem file {raw} does not exist (--problems / {ENV_VAR})")
        name = f"jaxbasin_problem_{path.stem}_{abs(hash(str(path))) % 10**8}"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses and pickling look modules up here
        sys.path.insert(0, str(path.parent))  # its dynamics file next to it
        try:
            spec.loader.exec_module(module)
        finally:
            sys.path.remove(str(path.parent))
        _LOADED.add(str(path))
