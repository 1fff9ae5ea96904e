"""Benchmark of the scLTL -> DFA construction (quadlab.spec.automaton, paper Def. III.2).

Formula families over p1..pn, n = 1..12:

  seq    F (p1 & F (p2 & ... & F pn))             visit p1, ..., pn in this order
  conj   F p1 & F p2 & ... & F pn                  visit all, in any order
  order  !p2 U (p1 & !p3 U (p2 & ... & F pn))      visit p1, ..., pn in order, and
                                                   never p(i+1) before p(i)

Each formula is built (parse, co-safety check, progression, minimisation) with
the singleton alphabet (one letter per proposition, what the transition
system emits) and the powerset alphabet (all 2^n letters; only while 2^n <=
--max-letters, 4096 by default, and while the previous n of the family took
less than --budget seconds).  The time is the best of --repeats runs.

Comparison with ltlf2dfa + MONA (PyPI ``ltlf2dfa``, Debian ``mona``), when
both are installed: ltlf2dfa translates the formula under LTLf semantics
(finite traces, ``X`` = strong next) to a MONA program and MONA returns the
minimal DFA over 2^AP.  For these co-safe formulas in negation normal form a
finite trace satisfies the formula under LTLf iff it is an informative good
prefix, so with the powerset alphabet both tools build the minimal DFA of the
same language and the state counts must be equal (MONA's pre-initial state 0
is not counted).  ltlf2dfa has no singleton alphabet: the same formula is
given to MONA conjoined with "every position has exactly one proposition";
its minimal DFA then has one more state than quadlab's exactly when quadlab's
automaton has no rejecting sink (MONA needs one for the other letters).  The
ltlf2dfa time is its parser + MONA program generation + the MONA run (it does
not include ltlf2dfa's optional sympy simplification of the DOT guards).

Hostile input (issue 8), after the families: formulas nested --depth levels
deep (default 1000 and 5000; no stage recurses on the depth, and beyond
quadlab.spec.scltl.MAX_DEPTH the formula is refused in one line), and how fast
``F p0 & ... & F p19`` (2^20 states) is refused by the state limit
(--max-states, default the library's 100000).

    .venv/bin/python benchmarks/bench_automaton.py
    .venv/bin/python benchmarks/bench_automaton.py --max-n 8 --no-ltlf2dfa
    .venv/bin/python benchmarks/bench_automaton.py --max-n 0 --depth 1000,5000
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quadlab.spec.automaton import DEFAULT_MAX_STATES, AutomatonTooLarge, fsa_from_formula  # noqa: E402
from quadlab.spec.scltl import FormulaError  # noqa: E402
from quadlab.spec.scltl import Formula, parse  # noqa: E402


# --------------------------------------------------------------------------
# Formula families
# --------------------------------------------------------------------------
def seq(n: int) -> str:
    body = f"p{n}"
    for i in range(n - 1, 0, -1):
        body = f"p{i} & F ({body})"
    return f"F ({body})"


def conj(n: int) -> str:
    return " & ".join(f"F p{i}" for i in range(1, n + 1))


def order(n: int) -> str:
    body = f"F p{n}"
    for i in range(n - 1, 0, -1):
        body = f"!p{i + 1} U (p{i} & {body})"
    return body


FAMILIES = {"seq": seq, "conj": conj, "order": order}


# --------------------------------------------------------------------------
# quadlab
# --------------------------------------------------------------------------
def best_time(fn, repeats: int) -> tuple[float, object]:
    """Best wall time of ``repeats`` calls (a single call if the first is slow)."""
    best, result = float("inf"), None
    for _k in range(repeats):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
        if best > 1.0:
            break
    return best, result


# --------------------------------------------------------------------------
# ltlf2dfa + MONA
# --------------------------------------------------------------------------
class Ltlf2Dfa:
    """Minimal DFA sizes and times from ltlf2dfa + MONA."""

    STATES = re.compile(r"Automaton has (\d+) states")

    def __init__(self):
        from ltlf2dfa.base import MonaProgram
        from ltlf2dfa.parser.ltlf import LTLfParser

        self.parser = LTLfParser()
        self.header = MonaProgram.HEADER
        self.tmp = Path(tempfile.mkdtemp(prefix="bench_automaton_"))

    @staticmethod
    def ltlf_text(f: Formula) -> str:
        """Fully parenthesised text in ltlf2dfa's syntax (no reliance on its precedences)."""
        if f.op == "atom":
            return f.name
        if f.op in ("true", "false"):
            return f.op
        if f.op == "!":
            return f"!({Ltlf2Dfa.ltlf_text(f.operand)})"
        if f.op in ("X", "F", "G"):
            return f"{f.op}({Ltlf2Dfa.ltlf_text(f.operand)})"
        return f"({Ltlf2Dfa.ltlf_text(f.left)}) {f.op} ({Ltlf2Dfa.ltlf_text(f.right)})"

    def powerset(self, text: str) -> int | None:
        """Parse, translate, run MONA; states of the minimal DFA over 2^AP."""
        f = self.parser(self.ltlf_text(parse(text)))
        out = f.to_dfa(mona_dfa_out=True)
        m = self.STATES.search(out or "")
        return int(m.group(1)) - 1 if m else None

    def singleton(self, text: str) -> int | None:
        """Same, with MONA restricted to traces whose letters are singletons."""
        f = self.parser(self.ltlf_text(parse(text)))
        names = [v.upper() for v in f.find_labels()]
        some = " | ".join(f"y in {v}" for v in names)
        excl = " & ".join(f"~(y in {a} & y in {b})"
                          for i, a in enumerate(names) for b in names[i + 1:]) or "true"
        program = (f"{self.header};\nvar2 {', '.join(names)};\n"
                   f"({f.to_mona()}) & (all1 y: y in $ => (({some}) & {excl}));\n")
        path = self.tmp / "singleton.mona"
        path.write_text(program)
        run = subprocess.run(["mona", "-q", "-u", "-w", str(path)], capture_output=True,
                             text=True, timeout=120)
        m = self.STATES.search(run.stdout)
        return int(m.group(1)) - 1 if m else None


def ltlf2dfa_or_reason() -> tuple[Ltlf2Dfa | None, str]:
    try:
        import ltlf2dfa  # noqa: F401
    except ImportError:
        return None, "ltlf2dfa is not installed (.venv/bin/pip install ltlf2dfa)"
    if shutil.which("mona") is None:
        return None, "the mona binary is not on PATH (apt-get install mona)"
    try:
        tool = Ltlf2Dfa()
        if tool.powerset("F a") != 2:
            return None, "ltlf2dfa/MONA gave an unexpected answer for F a"
    except Exception as exc:  # noqa: BLE001 - the comparison is optional
        return None, f"ltlf2dfa/MONA failed: {exc}"
    return tool, ""


# --------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--max-n", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--max-letters", type=int, default=4096,
                    help="largest powerset alphabet to build (default 4096)")
    ap.add_argument("--budget", type=float, default=5.0,
                    help="stop a family/alphabet after a construction slower than this (s)")
    ap.add_argument("--no-ltlf2dfa", action="store_true")
    ap.add_argument("--depth", default="1000,5000",
                    help="nesting depths of the hostile formulas (default 1000,5000)")
    ap.add_argument("--max-states", type=int, default=DEFAULT_MAX_STATES,
                    help="state limit for the refusal of F p0 & ... & F p19")
    args = ap.parse_args(argv)

    tool, reason = (None, "disabled by --no-ltlf2dfa") if args.no_ltlf2dfa else ltlf2dfa_or_reason()
    print("quadlab.spec.automaton benchmark (times are best of "
          f"{args.repeats}; construction = parse + co-safety + progression + minimisation)")
    print("ltlf2dfa + MONA: " + ("compared in this run" if tool else f"not compared: {reason}"))
    fsa_from_formula("F (a & X b) | c U d")          # warm-up (imports, regex compilation)

    header = (f"{'family':6} {'n':>2} {'alphabet':9} {'letters':>7} {'states':>6} "
              f"{'quadlab ms':>10}")
    if tool:
        header += f"  {'MONA states':>11} {'expected':>8} {'match':>5} {'ltlf2dfa ms':>11} {'ratio':>7}"
    rows, skipped, mismatches = [], [], []
    goal_worst = (0.0, "")
    for name in args.families.split(","):
        family = FAMILIES[name]
        print()
        print(header)
        print("-" * len(header))
        for alphabet in ("singleton", "powerset"):
            over_budget = None
            for n in range(1, args.max_n + 1):
                text = family(n)
                letters = n if alphabet == "singleton" else 2 ** n
                if alphabet == "powerset" and letters > args.max_letters:
                    skipped.append(f"{name} powerset n={n}..{args.max_n}: 2^{n} = {letters} "
                                   f"letters > {args.max_letters}")
                    break
                if over_budget is not None:
                    skipped.append(f"{name} {alphabet} n={n}..{args.max_n}: n={over_budget} "
                                   f"already took more than {args.budget:g} s")
                    break
                t_q, fsa = best_time(lambda: fsa_from_formula(text, alphabet=alphabet),
                                     args.repeats)
                if t_q > args.budget:
                    over_budget = n
                if n <= 8 and t_q > goal_worst[0]:
                    goal_worst = (t_q, f"{name} n={n} {alphabet}")
                line = (f"{name:6} {n:>2} {alphabet:9} {letters:>7} {fsa.number_of_states:>6} "
                        f"{t_q * 1e3:>10.2f}")
                if tool:
                    run = tool.powerset if alphabet == "powerset" else tool.singleton
                    t_l, mona = best_time(lambda: run(text), args.repeats)
                    expected = fsa.number_of_states + (1 if alphabet == "singleton" and fsa.sink is None else 0)
                    ok = mona == expected
                    if not ok:
                        mismatches.append(f"{name} n={n} {alphabet}: MONA {mona}, expected {expected}")
                    line += (f"  {mona if mona is not None else '-':>11} {expected:>8} "
                             f"{'yes' if ok else 'NO':>5} {t_l * 1e3:>11.2f} {t_l / t_q:>6.1f}x")
                rows.append(line)
                print(line, flush=True)

    print()
    print("ratio = ltlf2dfa time / quadlab time (above 1: quadlab is faster)" if tool else "")
    for s in skipped:
        print(f"skipped: {s}")
    if tool:
        print("sizes: " + ("all equal to the expected MONA sizes" if not mismatches
                           else "MISMATCHES: " + "; ".join(mismatches)))
    if rows:
        verdict = "met" if goal_worst[0] < 0.1 else "NOT met"
        print(f"goal 'every formula with n <= 8 under 0.1 s': {verdict} "
              f"(slowest: {goal_worst[1]}, {goal_worst[0] * 1e3:.1f} ms)")
    hostile(args)
    return 1 if mismatches else 0


DEEP_SHAPES = {
    "((( F a )))": lambda n: "(" * n + "F a" + ")" * n,
    "X X ... a": lambda n: "X " * n + "a",
    "F (a & F (b & ...))": lambda n: "".join(f"F ({'ab'[i % 2]} & " for i in range(n)) + "c" + ")" * n,
    "a & a & ...": lambda n: " & ".join(["a"] * n),
    "a U a U ... U b": lambda n: " U ".join(["a"] * n) + " U b",
}


def hostile(args) -> None:
    """Deep formulas and the state limit: one timing each (the machine's load shows)."""
    depths = [int(d) for d in args.depth.split(",") if d]
    print()
    print(f"{'deep formula':22} {'depth':>5} {'alphabet':9} {'states':>6} {'s':>7}  result")
    for name, make in DEEP_SHAPES.items():
        for n in depths:
            for alphabet in ("singleton", "powerset"):
                start = time.perf_counter()
                try:
                    fsa = fsa_from_formula(make(n), props=["a", "b", "c"], alphabet=alphabet)
                    result, states = "built", str(fsa.number_of_states)
                except FormulaError as exc:
                    result, states = f"refused: {str(exc)[:60]}", "-"
                print(f"{name:22} {n:>5} {alphabet:9} {states:>6} "
                      f"{time.perf_counter() - start:>7.2f}  {result}", flush=True)
    text = " & ".join(f"F p{i}" for i in range(20))
    start = time.perf_counter()
    try:
        fsa_from_formula(text, max_states=args.max_states)
        outcome = "built (limit not reached)"
    except AutomatonTooLarge as exc:
        outcome = str(exc)
    print(f"\nstate limit {args.max_states}: F p0 & ... & F p19 (2^20 states) stopped after "
          f"{time.perf_counter() - start:.1f} s: {outcome}")


if __name__ == "__main__":
    sys.exit(main())
