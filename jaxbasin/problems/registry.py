"""The registry of problems: the built-in systems are discovered, others loaded from files.

Every package ``jaxbasin/systems/<name>/`` with a ``problem.py`` is a built-in system: the
first call of ``problems()`` imports each such module, and each registers its ``Problem``
(``register``). Problem files outside the package are loaded with ``load_problem_files``
(the CLI's ``--problems FILE`` option, or the ``JAXBASIN_PROBLEMS`` environment variable:
paths separated by ``os.pathsep``). No list of systems is written down anywhere: adding a
system is adding its package (or its file).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import pkgutil
import sys
from pathlib import Path

from jaxbasin.problems.problem import Problem

ENV_VAR = "JAXBASIN_PROBLEMS"
#: The package whose sub-packages are the built-in systems.
SYSTEMS_PACKAGE = "jaxbasin.systems"

#: The registered problems by name (built-in ones are registered on first use).
PROBLEMS: dict[str, Problem] = {}
_LOADED_FILES: list[str] = []  # problem files loaded so far, in load order
_discovered = False


def add_unique(registry: dict, name: str, item, kind: type, replace: bool = False):
    """``registry[name] = item`` unless another item holds the name (``replace`` redefines
    it); ``item`` must be a ``kind``. Returns ``item``. The problem registry and
    ``jaxbasin reproduce``'s keys share it."""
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


def builtin_modules() -> list[str]:
    """The ``problem`` modules of the built-in system packages (``jaxbasin.systems.*``),
    by package name."""
    package = importlib.import_module(SYSTEMS_PACKAGE)
    found = []
    for info in pkgutil.iter_modules(package.__path__):
        if info.ispkg and (Path(info.module_finder.path) / info.name / "problem.py").is_file():
            found.append(f"{SYSTEMS_PACKAGE}.{info.name}.problem")
    return sorted(found)


def _discover() -> None:
    global _discovered
    if _discovered:
        return
    for module in builtin_modules():
        importlib.import_module(module)
    _discovered = True


def problems(engine: str | None = None) -> list[Problem]:
    """The registered problems ordered by ``Problem.order`` (then name), optionally of one
    engine."""
    _discover()
    load_problem_files(os.environ.get(ENV_VAR, ""))
    ordered = sorted(PROBLEMS.values(), key=lambda p: (p.order, p.name))
    return [p for p in ordered if engine is None or p.engine == engine]


def names(engine: str | None = None) -> list[str]:
    return [p.name for p in problems(engine)]


def with_plan(command: str) -> list[Problem]:
    """The problems that have ``command``'s plan (``Problem.plan``), in order."""
    return [p for p in problems() if p.plan(command) is not None]


def get(name: str, engine: str | None = None) -> Problem:
    """The problem called ``name``; ValueError naming the known ones otherwise, or, with
    ``engine``, naming the problem's engine and those of ``engine`` when it differs."""
    known = {p.name: p for p in problems()}
    if name not in known:
        raise ValueError(f"unknown system {name!r}; known systems: "
                         f"{', '.join(names(engine))}")
    problem = known[name]
    if engine is not None and problem.engine != engine:
        raise ValueError(f"{name!r} is a problem of engine {problem.engine!r}, not "
                         f"{engine!r}; those of {engine!r}: {', '.join(names(engine))}")
    return problem


def get_with_plan(name: str, command: str) -> Problem:
    """The problem called ``name`` if it has ``command``'s plan; ValueError naming the plan
    and the systems that have it otherwise."""
    problem = get(name)
    if problem.plan(command) is None:
        field = {"learn": "setup", "reproduce": "reproductions"}.get(command, command)
        have = ", ".join(p.name for p in with_plan(command)) or "none"
        raise ValueError(f"{name} has no {command} plan (Problem.{field} is not set); "
                         f"jaxbasin {command} knows: {have}")
    return problem


def loaded_problem_files() -> list[str]:
    """The problem files loaded in this process, in load order (for worker processes)."""
    return list(_LOADED_FILES)


def load_problem_files(paths) -> None:
    """Import problem files or system packages (paths, or one string of paths separated by
    ``os.pathsep`` or commas); each registers its problems. A file is imported as a module
    (its folder is on ``sys.path`` while it loads, so it can import a dynamics file next to
    it); a folder holding ``__init__.py`` and ``problem.py`` -- a system package laid out as
    ``jaxbasin/systems/<name>/``, whose modules import each other relatively -- is imported
    as a package and its ``problem`` module run. Each path is loaded once per process."""
    if isinstance(paths, str):
        paths = [p for chunk in paths.split(os.pathsep) for p in chunk.split(",")]
    for raw in paths:
        raw = raw.strip()
        if not raw:
            continue
        path = Path(raw).expanduser().resolve()
        if str(path) in _LOADED_FILES:
            continue
        if path.is_dir():
            _load_system_package(path, raw)
            _LOADED_FILES.append(str(path))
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
        except Exception as err:
            sys.modules.pop(name, None)
            raise ProblemFileError(_broken_file_line(raw, path, err)) from err
        finally:
            sys.path.remove(str(path.parent))
        _LOADED_FILES.append(str(path))


class ProblemFileError(ValueError):
    """A problem file (or system package) that cannot be loaded: a syntax error, a missing
    import, an exception while it runs. The message is one line naming the file, the line
    and the error; the original exception is its ``__cause__`` (``jaxbasin --debug`` prints
    its traceback)."""


def _broken_file_line(raw: str, path: Path, err: BaseException) -> str:
    """'problem file RAW, line N: ErrorType: message' for ``err`` raised while loading
    ``path`` (a file, or a package folder: then the file of the package where it was
    raised). The line is the syntax error's, else the deepest frame inside ``path``."""
    where, line = None, None
    if isinstance(err, SyntaxError) and err.filename:
        where, line = err.filename, err.lineno
    else:
        tb = err.__traceback__
        while tb is not None:
            frame_file = tb.tb_frame.f_code.co_filename
            try:
                inside = Path(frame_file).resolve().is_relative_to(path)
            except (OSError, ValueError):
                inside = False
            if inside:
                where, line = frame_file, tb.tb_lineno
            tb = tb.tb_next
    shown = raw
    if where is not None and Path(where).resolve() != path:
        shown = str(Path(raw) / Path(where).resolve().relative_to(path)) \
            if path.is_dir() else where
    message = (err.msg if isinstance(err, SyntaxError) else str(err)).strip()
    message = message.splitlines()[0] if message else "(no message)"
    at = f", line {line}" if line is not None else ""
    return (f"problem file {shown}{at}: {type(err).__name__}: {message} (--problems / "
            f"{ENV_VAR}; jaxbasin --debug shows the traceback)")


def _load_system_package(path: Path, raw: str) -> None:
    """Import the system package at ``path`` under a name of its own and run its
    ``problem`` module (``load_problem_files``)."""
    if not (path / "__init__.py").is_file() or not (path / "problem.py").is_file():
        raise ValueError(f"--problems {raw}: a folder must be a system package holding "
                         "__init__.py and problem.py (as jaxbasin/systems/<name>/)")
    name = f"jaxbasin_system_{path.name}_{abs(hash(str(path))) % 10**8}"
    spec = importlib.util.spec_from_file_location(
        name, path / "__init__.py", submodule_search_locations=[str(path)])
    package = importlib.util.module_from_spec(spec)
    sys.modules[name] = package
    try:
        spec.loader.exec_module(package)
        importlib.import_module(f"{name}.problem")
    except Exception as err:
        for loaded in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
            sys.modules.pop(loaded, None)
        raise ProblemFileError(_broken_file_line(raw, path, err)) from err
