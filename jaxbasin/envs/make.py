"""``make(name, **options)``: the gymnax environment of any problem with a learn plan.

The convention of ``gymnax.make``: ``env, env_params = jaxbasin.envs.make("compass-walker")``.
Every problem with a learn plan (``jaxbasin.problems.registry.with_plan("learn")``) has an
environment, built from its setup's decision task (``Problem.make_setup``): adding a system
adds its environment, with no code of its own.
"""

from __future__ import annotations

from jaxbasin.envs.environment import EnvParams, TaskEnv
from jaxbasin.problems import registry

#: ``make``'s options that go to the environment; the others go to ``Problem.make_setup``.
ENV_OPTIONS = ("continuous", "reward", "horizon")
SETUP_OPTIONS = ("grid", "passive", "batch", "episodes")

_SETUPS: dict = {}  # setups by (name, setup options): a setup builds its reference once
_ENVS: dict = {}  # environments by (name, options): one object, so its compiled code is shared


def names() -> list[str]:
    """The problems with an environment (those with a learn plan), in the problems' order."""
    return [p.name for p in registry.with_plan("learn")]


def _key(name: str, options: dict):
    return (name, tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                               for k, v in options.items())))


def problem_setup(name: str, **options):
    """The setup of problem ``name`` with ``Problem.make_setup`` options (grid, passive,
    horizon, ...), built once per process and options."""
    problem = registry.get_with_plan(name, "learn")
    key = _key(name, options)
    if key not in _SETUPS:
        _SETUPS[key] = problem.make_setup(**options)
    return _SETUPS[key]


def make(name: str, **options) -> tuple[TaskEnv, EnvParams]:
    """The gymnax environment of problem ``name`` and its default parameters.

    Options: ``continuous`` (bool; a ``Box`` of the input value where the system has a
    continuous scalar input, e.g. the walker's hip torque), ``reward`` ("goal", the
    thesis's, or "shaped", ``jaxbasin.envs.environment``), ``horizon`` (decisions before
    truncation; default the problem's learning horizon), and the learn options of
    ``Problem.make_setup`` (``grid``: cell counts, used only by the task's cells;
    ``passive``: the problem's passive variant). Unknown options and problems raise
    ``ValueError`` naming the known ones. The same name and options give the same
    environment object (environments are stateless), so compiled code is shared."""
    unknown = sorted(set(options) - set(ENV_OPTIONS) - set(SETUP_OPTIONS))
    if unknown:
        raise ValueError(f"make: unknown option(s) {', '.join(unknown)}; options are "
                         f"{', '.join(ENV_OPTIONS + SETUP_OPTIONS)}")
    if name not in names():
        raise ValueError(f"no environment {name!r}: environments exist for the problems with "
                         f"a learn plan: {', '.join(names())}")
    key = _key(name, options)
    if key in _ENVS:
        return _ENVS[key], _ENVS[key].default_params
    setup_options = {k: v for k, v in options.items() if k in SETUP_OPTIONS}
    horizon = options.get("horizon")
    setup = problem_setup(name, **setup_options)
    env = TaskEnv(setup.task, int(horizon if horizon is not None else setup.cfg.horizon),
                  name=name, continuous=bool(options.get("continuous", False)),
                  reward=options.get("reward", "goal"))
    _ENVS[key] = env
    return env, env.default_params
