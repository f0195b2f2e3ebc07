"""Floating-point operations of a compiled step, counted from XLA's optimized HLO.

    .venv/bin/python benchmarks/probes/hlo_count.py [--substeps 4 10] [--batch 65536]
        [--measure] [--peak-gflops G]

XLA's ``compiled.cost_analysis()`` counts a loop body once, whatever its trip count, so it
undercounts a decision of S substeps by about S×. This script reads the optimized HLO text
(``jax.jit(f).lower(...).compile().as_text()``) instead and counts, per computation:

- every elementwise floating-point instruction (add, subtract, multiply, divide, min, max,
  negate, abs, sqrt, rsqrt, exp, log, sin, cos, tanh, power, atan2, floor, ceil, rounding,
  sign, and compare on float operands) as one operation per element of its result;
- a reduce (or reduce-window, scatter, select-and-scatter, map) as its reducer's
  operations once per element of its (first) input or update;
- a fusion, call or custom computation through the computation it calls;
- a ``while`` as (body + condition) × its trip count (``known_trip_count`` in its backend
  config; a loop without one is counted once and reported);
- a ``conditional`` as its most expensive branch (``jaxbasin.core.fusion.apart`` branches
  either compute the same or nothing, so this is the branch that runs when its predicate
  holds).

Printed: fp operations per slot of the vmapped thesis compass-walker ``decision_step`` for
each substep count (and the fit a + b·S), of the whole ``learn_step`` (decision, cells,
table reads, update, restarts) and, with ``--measure``, the fraction of the fp32 peak the
engine reaches (operations per learning step × steps per second of a timed ``learn`` run,
over ``--peak-gflops``, default 2 cores × 3.0 GHz × 2 FMA units × 8 lanes × 2 = 192).
"""

from __future__ import annotations

import argparse
import math
import re
import time

FP_ELEMENTWISE = {
    "add", "subtract", "multiply", "divide", "maximum", "minimum", "negate", "abs", "sqrt",
    "rsqrt", "cbrt", "exponential", "exponential-minus-one", "log", "log-plus-one", "sine",
    "cosine", "tan", "tanh", "power", "atan2", "floor", "ceil", "round-nearest-even",
    "round-nearest-afz", "sign", "remainder", "logistic", "erf",
}
REDUCERS = {"reduce", "reduce-window", "scatter", "select-and-scatter", "map"}
_FLOAT = re.compile(r"^(f16|bf16|f32|f64)\[")
_HEADER = re.compile(r"^(?:ENTRY\s+)?%?([\w.\-]+)\s*\(.*\)\s*->\s*.*\{\s*$")


def _elements(type_str: str) -> int:
    """Elements of an array type ``f32[65536,4]{1,0}`` (1 for a scalar; 0 for tuples)."""
    m = re.match(r"^\w+\[([\d,]*)\]", type_str)
    if not m:
        return 0
    dims = [int(d) for d in m.group(1).split(",") if d]
    return math.prod(dims) if dims else 1


def _split_type(rest: str) -> tuple[str, str]:
    """(result type, remainder) of the text after ``name =``; tuple types nest parens."""
    rest = rest.strip()
    if rest.startswith("("):
        depth = 0
        for i, ch in enumerate(rest):
            depth += ch == "("
            depth -= ch == ")"
            if depth == 0:
                return rest[:i + 1], rest[i + 1:].strip()
    t, _, r = rest.partition(" ")
    return t, r.strip()


def parse_hlo(text: str) -> tuple[dict, str]:
    """Computations of an HLO module: name -> list of (name, type, opcode, operands, attrs),
    and the entry computation's name."""
    comps, entry, current = {}, None, None
    for line in text.splitlines():
        s = line.strip()
        if current is None:
            m = _HEADER.match(s)
            if m and not s.startswith("HloModule"):
                current = m.group(1)
                comps[current] = []
                if s.startswith("ENTRY"):
                    entry = current
            continue
        if s == "}":
            current = None
            continue
        m = re.match(r"^(?:ROOT\s+)?%?([\w.\-]+)\s*=\s*(.*)$", s)
        if not m:
            continue
        name, rest = m.groups()
        type_str, rest = _split_type(rest)
        op = re.match(r"^([\w\-]+)\((.*)$", rest)
        if not op:
            continue
        opcode, tail = op.groups()
        depth, end = 1, len(tail)
        for k, ch in enumerate(tail):
            depth += ch == "("
            depth -= ch == ")"
            if depth == 0:
                end = k
                break
        operands = re.findall(r"%([\w.\-]+)", tail[:end])
        comps[current].append((name, type_str, opcode, operands, tail[end + 1:]))
    return comps, entry


def count_fp(text: str) -> tuple[float, list[str]]:
    """fp operations of the entry computation of HLO ``text`` (module docstring), and notes
    (loops without a known trip count)."""
    comps, entry = parse_hlo(text)
    notes: list[str] = []
    memo: dict[str, float] = {}

    def called(attrs: str, key: str) -> list[str]:
        m = re.search(key + r"=\{?([^}\s,]+(?:,\s*%[\w.\-]+)*)\}?", attrs)
        return re.findall(r"%?([\w.\-]+)", m.group(1)) if m else []

    def comp_ops(cname: str) -> float:
        if cname in memo:
            return memo[cname]
        memo[cname] = 0.0  # recursion guard
        types = {n: t for n, t, *_ in comps.get(cname, [])}
        total = 0.0
        for name, type_str, opcode, operands, attrs in comps.get(cname, []):
            if opcode in FP_ELEMENTWISE and _FLOAT.match(type_str):
                total += _elements(type_str)
            elif opcode == "clamp" and _FLOAT.match(type_str):
                total += 2 * _elements(type_str)
            elif opcode == "compare" and operands and _FLOAT.match(types.get(operands[0], "")):
                total += _elements(type_str)
            elif opcode in REDUCERS:
                source = operands[2] if opcode == "scatter" and len(operands) > 2 else (
                    operands[0] if operands else "")
                per = sum(comp_ops(c) for c in called(attrs, "to_apply"))
                total += per * _elements(types.get(source, ""))
            elif opcode in ("fusion", "call", "custom-call", "async-start"):
                total += sum(comp_ops(c) for c in called(attrs, "calls") +
                             called(attrs, "to_apply"))
            elif opcode == "while":
                trips = re.search(r'"known_trip_count":\{"n":"(\d+)"\}', attrs)
                n = int(trips.group(1)) if trips else 1
                if not trips:
                    notes.append(f"while {name} in {cname}: trip count unknown, counted once")
                total += n * sum(comp_ops(c) for c in called(attrs, "body") +
                                 called(attrs, "condition"))
            elif opcode == "conditional":
                branches = (called(attrs, "branch_computations") or
                            called(attrs, "true_computation") +
                            called(attrs, "false_computation"))
                total += max((comp_ops(c) for c in branches), default=0.0)
        memo[cname] = total
        return total

    return comp_ops(entry), notes


_JAXPR_FP = {
    "add", "sub", "mul", "div", "max", "min", "neg", "abs", "sqrt", "rsqrt", "cbrt", "exp",
    "exp2", "expm1", "log", "log1p", "sin", "cos", "tan", "tanh", "pow", "atan2", "floor",
    "ceil", "round", "sign", "rem", "logistic", "erf", "integer_pow", "square",
    "lt", "le", "gt", "ge", "eq", "ne", "reduce_max", "reduce_min", "reduce_sum",
}


def count_jaxpr(f, *args) -> float:
    """fp operations of ``f``'s jaxpr as written, before XLA: the same rules as
    ``count_fp`` (elementwise float primitives and float comparisons per element of their
    output, reductions per input element, loops × their trip count, ``cond`` as its most
    expensive branch), so ``count_fp`` / ``count_jaxpr`` is what XLA's fusion adds by
    recomputing values inside the fusions that use them."""
    import jax
    import numpy as np

    def size(v):
        return int(np.prod(v.aval.shape)) if hasattr(v.aval, "shape") else 1

    def is_float(v):
        return hasattr(v.aval, "dtype") and np.issubdtype(v.aval.dtype, np.floating)

    def walk(jaxpr) -> float:
        total = 0.0
        for e in jaxpr.eqns:
            name = e.primitive.name
            if name in _JAXPR_FP and (any(is_float(v) for v in e.invars)):
                src = e.invars[0] if name.startswith("reduce_") else e.outvars[0]
                total += size(src)
            elif name == "while":
                body, cond = e.params["body_jaxpr"].jaxpr, e.params["cond_jaxpr"].jaxpr
                trips = _fori_trips(e)
                total += trips * (walk(body) + walk(cond))
            elif name == "scan":
                total += e.params["length"] * walk(e.params["jaxpr"].jaxpr)
            elif name == "cond":
                total += max(walk(b.jaxpr) for b in e.params["branches"])
            else:
                for p in ("jaxpr", "call_jaxpr", "fun_jaxpr"):
                    sub = e.params.get(p)
                    if sub is not None:
                        total += walk(getattr(sub, "jaxpr", sub))
        return total

    return walk(jax.make_jaxpr(f)(*args).jaxpr)


def _fori_trips(eqn) -> int:
    """Trip count of a jaxpr ``while``: 1 (a ``fori_loop`` with static bounds is a
    ``scan``, counted by its length; a data-dependent loop runs an unknown number of
    times)."""
    return 1


def hlo_of(f, *args) -> str:
    """The optimized HLO text of ``jax.jit(f)`` at ``args``."""
    import jax

    return jax.jit(f).lower(*args).compile().as_text()


def walker_counts(substeps: int, batch: int):
    """(fp ops per slot of the vmapped decision, per slot of a learn_step, the setup)."""
    import jax
    import jax.numpy as jnp

    from jaxbasin.learn import qlearning as ql
    from jaxbasin.simulate.decision import decision_step
    from jaxbasin.systems.compass_walker.problem import walker_setup

    setup = walker_setup(batch=batch, substeps=substeps)
    task, cfg = setup.task, setup.cfg
    key_init, seed = ql.run_keys(0)
    q = ql.init_tables(key_init, cfg, task.grid.n_cells, task.n_actions)
    slots = ql.init_slots(task, cfg, seed, 0, 10**9)
    a = jnp.full((batch,), 3, jnp.int32)

    def decide(w, st, a):
        return jax.vmap(lambda s_, a_: decision_step(w, s_, a_, task.settings))(st, a)

    dec, notes = count_fp(hlo_of(decide, task.system, slots.state, a))
    written = count_jaxpr(decide, task.system, slots.state, a)

    def step(task, q, slots, seed):
        return ql.learn_step(task, cfg, q, slots, seed, 10**9)[:2]

    whole, notes2 = count_fp(hlo_of(step, task, q, slots, seed))
    for n in notes + notes2:
        print("  note:", n)
    return dec / batch, whole / batch, written / batch, setup


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--substeps", type=int, nargs="+", default=[4, 10])
    ap.add_argument("--batch", type=int, default=65536)
    ap.add_argument("--measure", action="store_true",
                    help="time learn (2^21 episodes, best of 3) and give the fraction of peak")
    ap.add_argument("--peak-gflops", type=float, default=2 * 3.0 * 2 * 8 * 2)
    args = ap.parse_args()
    per = {}
    for s in args.substeps:
        dec, whole, written, setup = walker_counts(s, args.batch)
        per[s] = (dec, written)
        print(f"substeps {s}: decision_step {dec:,.0f} fp ops per slot as compiled "
              f"({written:,.0f} as written in the jaxpr, {dec / written:.2f}x), "
              f"learn_step {whole:,.0f} per slot as compiled")
        if args.measure:
            from jaxbasin.learn.qlearning import learn

            runs = [learn(setup.task, setup.cfg, 1 << 21, seed=r) for r in range(3)]
            best = max(runs, key=lambda r: r.episodes_per_s)
            steps_per_s = best.steps / best.seconds
            gflops = whole * args.batch * steps_per_s / 1e9
            print(f"  measured: {best.episodes_per_s:,.0f} episodes/s, {steps_per_s:,.1f} "
                  f"steps/s of {args.batch} slots: {gflops:.1f} GFLOP/s, "
                  f"{100 * gflops / args.peak_gflops:.1f} % of {args.peak_gflops:g} "
                  f"(load {open('/proc/loadavg').read().split()[0]}, {time.ctime()})")
    if len(per) >= 2:
        (s0, (d0, w0)), (s1, (d1, w1)) = sorted(per.items())[:2]
        b, bw = (d1 - d0) / (s1 - s0), (w1 - w0) / (s1 - s0)
        print(f"decision fit: {d0 - b * s0:,.0f} + {b:,.0f}·S fp ops per slot-decision as "
              f"compiled, {w0 - bw * s0:,.0f} + {bw:,.0f}·S as written")


if __name__ == "__main__":
    main()
