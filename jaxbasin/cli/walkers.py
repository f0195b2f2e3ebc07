"""``jaxbasin simulate`` for the walkers (issue 15): time-stepped runs of the three-contact
compass walker and the four- and seven-link walkers.

    jaxbasin simulate compass-contact|four-link|seven-link [--state Q,V] [--dt DT]
                                                          [--t-final T] [--out DIR]

Writes ``DIR/trajectory.npz`` (``t`` (n,), ``q``, ``v`` (n, dof), ``contacts`` (n, c) bool:
closed at each step's midpoint, all open at t = 0; ``residual``, ``status`` (n,), ``dt``),
``DIR/settings.json`` (system, dt, t_final, state, steps, unsolved steps) and a stick-figure
figure, ``DIR/walk.png``. ``--state`` is the full ``(q, v)``, 2 × dof comma-separated
numbers. Without it the four- and seven-link walkers stand at rest in their stance
(``stance_q``) and the compass walker starts on the double-stance slice at
``(θ, θ') = (0.2, -0.2)``, next to its passive gait (``jaxbasin gait compass-contact``).

Units: the multilink walkers in m and s (default dt 5 ms, the push-recovery step), the
compass walker in its leg length and τ = sqrt(l/g) (default dt 1e-3 τ); its legs are
relabelled at every heel strike, so ``q[:, 2]`` is always the stance leg. Float32, as the
experiments run them. A thin layer over ``jaxbasin.systems.multilink.problem`` and
``jaxbasin.systems.compass_contact.problem``; ``add_walker_parsers`` adds the systems to the
``simulate`` sub-command's parser.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from jaxbasin.problems.checks import check_time_span

DT_RANGE = (0.0, 0.1)  # (low open, high closed]
T_FINAL_RANGE = (0.0, 1e4)
MAX_STEPS = 2_000_000
#: system -> (help, default dt, default t_final, time unit)
WALKERS = {
    "compass-contact": ("three-contact compass walker on a slope (thesis §2.3.1, Fig. 6.14)",
                        1e-3, 12.0, "τ"),
    "four-link": ("four-link walker standing on flat ground (thesis §2.3.2, Fig. 2.3)",
                  5e-3, 1.0, "s"),
    "seven-link": ("seven-link walker with feet (thesis §2.3.3, Fig. 2.4)", 5e-3, 1.0, "s"),
}
ARRAYS = ("t", "q", "v", "contacts", "residual", "status", "dt")


def add_walker_parsers(systems) -> None:
    """Add ``compass-contact``, ``four-link`` and ``seven-link`` to the ``simulate``
    sub-command's ``add_subparsers()`` object."""
    for name, (text, dt, t_final, unit) in WALKERS.items():
        c = systems.add_parser(name, help=text)
        c.add_argument("--state", metavar="Q,V",
                       help="the start (q, v): 2 x dof comma-separated numbers (default: "
                            + ("(θ, θ') = (0.2, -0.2) on the double-stance slice"
                               if name == "compass-contact" else "standing at rest") + ")")
        c.add_argument("--dt", type=float, default=dt,
                       help=f"time step in {unit}, in (0, 0.1] (default {dt:g})")
        c.add_argument("--t-final", type=float, default=t_final,
                       help=f"end time in {unit}, in (0, 10000] (default {t_final:g})")
        out = f"runs/{name}"
        c.add_argument("--out", default=out, help=f"output folder (default {out})")
        c.set_defaults(func=cmd_simulate_walker, walker_name=name)


def make_walker(name: str):
    """The system of ``name`` with its defaults."""
    if name == "compass-contact":
        from jaxbasin.systems.compass_contact.dynamics import CompassContact
        return CompassContact()
    from jaxbasin.systems.multilink.dynamics import FourLinkWalker, SevenLinkWalker
    return SevenLinkWalker() if name == "seven-link" else FourLinkWalker()


def parse_state(text: str | None, walker) -> tuple[np.ndarray, np.ndarray] | None:
    """``--state`` as ``(q, v)`` (dof,) each, or None; ValueError naming ``--state``, the
    expected length and the coordinates."""
    if text is None:
        return None
    dof = int(walker.n_dof)
    names = list(walker.state_names)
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


def check_walker_args(args) -> None:
    """ValueError naming the option and its allowed range."""
    check_time_span(args.dt, args.t_final, DT_RANGE, T_FINAL_RANGE, MAX_STEPS)


def simulate(name: str, walker, state, dt: float, t_final: float) -> tuple[dict, object]:
    """The run as plain arrays (``ARRAYS`` among them) and its figure."""
    if name == "compass-contact":
        from jaxbasin.systems.compass_contact.plots import plot_walk
        from jaxbasin.systems.compass_contact.simulate import simulate_contact_walker
        from jaxbasin.systems.compass_contact.stepper import contact_walker_settings

        run = simulate_contact_walker(t_final=t_final, walker=walker,
                                 settings=contact_walker_settings(dt=dt), state=state)
        return run, plot_walk(run, every=max(1, (len(run["t"]) - 1) // 40))
    from jaxbasin.systems.multilink.plots import plot_stick_strip
    from jaxbasin.systems.multilink.simulate import simulate_multilink

    q0, v0 = (None, None) if state is None else state
    run = simulate_multilink(walker, q0, v0, t_final=t_final, dt=dt)
    run["dt"] = dt
    return run, plot_stick_strip(run, walker.contact_names)


def cmd_simulate_walker(args) -> int:
    from jaxbasin.core.system import UNSOLVED

    check_walker_args(args)
    walker = make_walker(args.walker_name)
    state = parse_state(args.state, walker)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    run, fig = simulate(args.walker_name, walker, state, args.dt, args.t_final)
    data = {k: np.asarray(run[k]) for k in ARRAYS}
    data["contacts"] = data["contacts"].astype(bool)
    np.savez(out / "trajectory.npz", **data)
    fig.savefig(out / "walk.png", dpi=110)
    settings = {"system": args.walker_name, "dt": args.dt, "t_final": args.t_final,
                "state": np.concatenate([data["q"][0], data["v"][0]]).tolist(),
                "state_names": list(walker.state_names), "steps": int(data["t"].size - 1),
                "contact_names": list(walker.contact_names[:data["contacts"].shape[1]]),
                "unsolved_steps": int((data["status"] == UNSOLVED).sum()),
                "max_residual": float(data["residual"].max())}
    (out / "settings.json").write_text(json.dumps(settings, indent=2))
    print(json.dumps(settings))
    print(f"wrote {out / 'trajectory.npz'}, settings.json and walk.png in {out}")
    return 0
