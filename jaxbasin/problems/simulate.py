"""What every ``jaxbasin simulate SYSTEM`` plan shares (thesis §2.4.1, Moreau time-stepping):
the ``--dt``/``--t-final``/``--out`` options as data, their checks, ``--state`` parsing, and
writing a run. Every simulate command writes the same files in the same format:
``OUT/trajectory.npz`` (the arrays), ``OUT/summary.json`` (the settings and what the run
did: strict JSON, indented by 2, written by ``write_summary``, which prints the same JSON on
stdout) and its figures (PNG).

A system's simulate plan (``CommandPlan``, declared in its package) names its options and
its ``run(problem, args)``; a run of the contact-trajectory kind (the walkers of issue 15:
``t``, ``q``, ``v``, ``contacts``, ``residual``, ``status``, ``dt``) is
``run_contact_trajectory`` with the system's own simulation function, e.g.

    SIMULATE = CommandPlan(
        run=partial(run_contact_trajectory, simulate=my_simulation),
        options=contact_trajectory_options(dt=5e-3, t_final=1.0, unit="s",
                                           start="standing at rest"))
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from jaxbasin.core.system import UNSOLVED
from jaxbasin.problems.checks import check_time_span
from jaxbasin.problems.problem import Option

#: ``--dt`` and ``--t-final`` ranges, (low open, high closed], in the system's time unit.
DT_RANGE = (0.0, 0.1)
T_FINAL_RANGE = (0.0, 1e4)
#: Steps (t_final / dt) a contact-trajectory run may take at most.
CONTACT_MAX_STEPS = 2_000_000
#: Resolution of the figures a simulation writes (dots per inch).
FIGURE_DPI = 110
#: The arrays of a contact-trajectory run, in ``trajectory.npz``: ``t`` (n,), ``q``, ``v``
#: (n, dof), ``contacts`` (n, c) bool, ``residual``, ``status`` (n,), ``dt`` ().
CONTACT_ARRAYS = ("t", "q", "v", "contacts", "residual", "status", "dt")


def time_span_options(dt: float, t_final: float, unit: str, out: str,
                      t_final_note: str = "") -> tuple[Option, ...]:
    """``--dt``, ``--t-final`` (defaults ``dt``, ``t_final`` in ``unit``; ``t_final_note``
    follows the default in the help, e.g. ", the thesis's Te") and ``--out`` (default
    ``out``) as options of a simulate plan."""
    return (
        Option(("--dt",), {"type": float, "default": dt,
                           "help": f"time step in {unit}, in (0, 0.1] (default {dt:g})"}),
        Option(("--t-final",), {"type": float, "default": t_final,
                                "help": f"end time in {unit}, in (0, 10000] (default "
                                        f"{t_final:g}{t_final_note})"}),
        Option(("--out",), {"default": out, "help": f"output folder (default {out})"}),
    )


def state_option(start: str) -> Option:
    """``--state Q,V``: the start ``(q, v)``; ``start`` says what the default is."""
    return Option(("--state",), {"metavar": "Q,V",
                                 "help": "the start (q, v): 2 x dof comma-separated numbers "
                                         f"(default: {start})"})


def contact_trajectory_options(dt: float, t_final: float, unit: str, start: str,
                               out: str) -> tuple[Option, ...]:
    """The options of a contact-trajectory plan: ``--state`` (default described by
    ``start``), ``--dt``, ``--t-final`` and ``--out``."""
    return (state_option(start), *time_span_options(dt, t_final, unit, out))


def check_span(args, max_steps: int) -> None:
    """``args.dt`` and ``args.t_final`` in ``DT_RANGE`` / ``T_FINAL_RANGE``, ``dt <=
    t_final``, at most ``max_steps`` steps; ValueError naming the option."""
    check_time_span(args.dt, args.t_final, DT_RANGE, T_FINAL_RANGE, max_steps)


def parse_state(text: str | None, system) -> tuple[np.ndarray, np.ndarray] | None:
    """``--state`` as ``(q, v)`` ((dof,) each) of ``system`` (its ``n_dof`` and
    ``state_names``), or None; ValueError naming ``--state``, the expected length and the
    coordinates."""
    if text is None:
        return None
    dof = int(system.n_dof)
    names = list(system.state_names)
    layout = ", ".join(names + [f"d{n}" for n in names])
    expected = f"--state needs {2 * dof} comma-separated numbers ({layout})"
    try:
        values = np.array([float(x) for x in text.split(",")], float)
    except ValueError:
        raise ValueError(f"{expected}, got {text!r}") from None
    if values.size != 2 * dof:
        raise ValueError(f"{expected}, got {values.size}")
    if not np.isfinite(values).all():
        raise ValueError(f"{expected}, all finite, got {text!r}")
    return values[:dof], values[dof:]


def output_folder(text: str) -> Path:
    """``--out`` as a folder, created if missing."""
    out = Path(text)
    out.mkdir(parents=True, exist_ok=True)
    return out


def save_trajectory(out: Path, arrays: Mapping[str, np.ndarray]) -> Path:
    """``out/trajectory.npz`` holding ``arrays``; returns its path."""
    path = out / "trajectory.npz"
    np.savez(path, **arrays)
    return path


def save_figures(out: Path, figures: Mapping[str, object]) -> None:
    """Each matplotlib figure of ``figures`` as ``out/<name>`` at ``FIGURE_DPI``."""
    for name, fig in figures.items():
        fig.savefig(out / name, dpi=FIGURE_DPI)


SUMMARY = "summary.json"


def write_summary(out: Path, summary: Mapping) -> Path:
    """``out/summary.json``: ``summary`` as strict JSON indented by 2 (NaN and inf become
    null; ``jaxbasin.core.jsonio.write_json``), the same text printed on stdout; returns the
    path. Every ``jaxbasin simulate`` writes its summary this way."""
    from jaxbasin.core.jsonio import dumps, write_json

    path = out / SUMMARY
    write_json(path, summary)
    print(dumps(summary))
    return path


def contact_arrays(run: Mapping) -> dict[str, np.ndarray]:
    """The ``CONTACT_ARRAYS`` of a run as NumPy arrays, ``contacts`` as bool."""
    data = {k: np.asarray(run[k]) for k in CONTACT_ARRAYS}
    data["contacts"] = data["contacts"].astype(bool)
    return data


def contact_settings(name: str, args, system, data: Mapping[str, np.ndarray]) -> dict:
    """``summary.json`` of a contact-trajectory run: the system, ``dt``, ``t_final``, the
    start state (2 dof,) and its names, steps, the contacts' names, unsolved steps and the
    largest residual."""
    return {"system": name, "dt": args.dt, "t_final": args.t_final,
            "state": np.concatenate([data["q"][0], data["v"][0]]).tolist(),
            "state_names": list(system.state_names), "steps": int(data["t"].size - 1),
            "contact_names": list(system.contact_names[:data["contacts"].shape[1]]),
            "unsolved_steps": int((data["status"] == UNSOLVED).sum()),
            "max_residual": float(data["residual"].max())}


def run_contact_trajectory(problem, args, *, simulate: Callable,
                           max_steps: int = CONTACT_MAX_STEPS) -> int:
    """``jaxbasin simulate SYSTEM`` for a contact-trajectory plan: checks ``--dt``,
    ``--t-final`` and ``--state``, runs ``simulate(system, state, dt, t_final) -> (run,
    figure)`` (``run`` holds ``CONTACT_ARRAYS``; ``state`` is ``(q, v)`` or None for the
    system's default start) on ``problem.system()``, and writes ``OUT/trajectory.npz``,
    ``OUT/summary.json`` (``contact_settings``, ``write_summary``) and ``OUT/walk.png``."""
    check_span(args, max_steps)
    system = problem.system()
    state = parse_state(args.state, system)
    out = output_folder(args.out)
    run, fig = simulate(system, state, args.dt, args.t_final)
    data = contact_arrays(run)
    save_trajectory(out, data)
    save_figures(out, {"walk.png": fig})
    write_summary(out, contact_settings(problem.name, args, system, data))
    print(f"wrote {out / 'trajectory.npz'}, {SUMMARY} and walk.png in {out}")
    return 0
