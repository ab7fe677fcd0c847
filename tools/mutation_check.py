"""Mutation check: do the tests of a module catch one-line bugs in it?

    .venv/bin/python tools/mutation_check.py                      # every module below, 7 mutants each
    .venv/bin/python tools/mutation_check.py --modules order_spectrum rig_validation --per-module 12
    .venv/bin/python tools/mutation_check.py --list               # the mutants only, nothing run

A mutant is one line of one module changed in one of four ways, the bugs a review misses:
a flipped comparison (< and <=, > and >=, == and !=), a changed constant (an integer + 1, a float
x 1.2), a dropped check (the condition of an ``if`` whose body only raises, returns, continues or
breaks made False) and a swapped index (a constant subscript k -> k + 1, or -1 -> -2). Comparisons
and constants inside error messages (f-strings) and docstrings are left alone: changing them
changes no behaviour a test should hold.

Each mutant runs in a copy of the tree (git ls-files, in a temporary folder) against the test
files that exercise its module (MODULES), ``pytest -x`` with a per-mutant timeout (at least 3 x
the module's clean run, so a loaded machine does not pass for a hang); it is killed when the tests
fail or time out, and a kill by the timeout is reported as such ("timeout"). A module's mutants
stop when its time budget is spent (the rest are reported as not run). The mutants are a seeded
random sample of all candidates of a module (``--seed``), so a fresh seed is a fresh set. The
tests are first run once without a mutant; a module whose tests fail then is skipped (its mutants
are not run). Prints one line a mutant and the killed fraction; ``--json`` writes the results.
Exit code 0 when the killed fraction reaches ``--target``.
"""
from __future__ import annotations

import argparse
import ast
import io
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
import tokenize
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# module (under gear_dynamics/) -> the fast test files that exercise it (no ROS nodes started)
MODULES = {
    "io/can_codec.py": ["test/test_can_codec.py", "test/test_stale_inputs.py"],
    "hil/drive_input.py": ["test/test_hil_units.py", "test/test_stale_inputs.py"],
    "control/delay_feedback.py": ["test/test_control_delay_feedback.py", "test/test_control_washout.py",
                                  "test/test_stale_inputs.py"],
    "io/bag/writer.py": ["test/test_bag_format.py", "test/test_bag_record_fields.py"],
    "io/bag/reader.py": ["test/test_bag_record_fields.py", "test/test_bag_format.py", "test/test_bag_damage.py"],
    "io/bag/recover.py": ["test/test_bag_record_fields.py", "test/test_bag_damage.py"],
    "analysis/zero_one_test.py": ["test/test_analysis_zero_one_robust.py", "test/test_analysis_series_reference.py",
                                  "test/test_analysis_chaos.py"],
    "analysis/lyapunov_series.py": ["test/test_analysis_series_reference.py", "test/test_analysis_chaos.py"],
    "analysis/poincare.py": ["test/test_analysis_order_poincare.py"],
    "analysis/contact_regime.py": ["test/test_analysis_regime_boundaries.py", "test/test_analysis_window.py"],
    "analysis/order_spectrum.py": ["test/test_analysis_order_amplitudes.py", "test/test_analysis_regime_boundaries.py",
                                   "test/test_analysis_order_poincare.py"],
    "analysis/rig_validation.py": ["test/test_rig_validation_verdicts.py"],
    "io/output_paths.py": ["test/test_cli_output_paths.py"],
}
# functions that only draw (figures): a changed line width or margin is no behaviour a test holds
DRAWING = ("_figure", "_save")
FLIPS = {"<": "<=", "<=": "<", ">": ">=", ">=": ">", "==": "!=", "!=": "=="}
GUARD_BODIES = (ast.Raise, ast.Return, ast.Continue, ast.Break)


@dataclass(frozen=True)
class Mutant:
    module: str
    line: int
    kind: str
    before: str
    after: str


@dataclass
class Outcome:
    mutant: Mutant
    status: str          # killed | timeout (counted as killed) | survived | not run
    seconds: float


def _protected_lines(tree: ast.AST) -> set[int]:
    """Lines of docstrings, of raise statements (their messages) and of drawing functions."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name.endswith(DRAWING):
            out.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
        if isinstance(node, ast.Raise):
            out.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            out.update(range(body[0].lineno, (body[0].end_lineno or body[0].lineno) + 1))
    return out


def _token_mutants(module: str, source: str, protected: set[int]) -> list[Mutant]:
    """Flipped comparisons and changed constants, from the tokens (outside f-strings)."""
    lines = source.splitlines()
    found = []
    depth = 0
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        name = tokenize.tok_name[tok.type]
        if name == "FSTRING_START":
            depth += 1
        elif name == "FSTRING_END":
            depth -= 1
        row, col = tok.start
        if depth or row in protected or row > len(lines) or tok.start[0] != tok.end[0]:
            continue
        line = lines[row - 1]
        if tok.type == tokenize.OP and tok.string in FLIPS:
            new = line[:col] + FLIPS[tok.string] + line[tok.end[1]:]
            found.append(Mutant(module, row, "flipped comparison", line, new))
        elif tok.type == tokenize.NUMBER and not tok.string.endswith(("j", "J")):
            value = ast.literal_eval(tok.string.replace("_", ""))
            changed = repr(value + 1) if isinstance(value, int) else repr(value * 1.2 if value else 0.1)
            new = line[:col] + changed + line[tok.end[1]:]
            found.append(Mutant(module, row, "changed constant", line, new))
    return found


def _ast_mutants(module: str, source: str, tree: ast.AST) -> list[Mutant]:
    """Dropped checks (guard conditions made False) and swapped constant indices."""
    lines = source.splitlines()
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and len(node.body) == 1 and isinstance(node.body[0], GUARD_BODIES) \
                and node.test.lineno == node.test.end_lineno:
            line = lines[node.test.lineno - 1]
            new = line[:node.test.col_offset] + "False" + line[node.test.end_col_offset:]
            found.append(Mutant(module, node.test.lineno, "dropped check", line, new))
        elif isinstance(node, ast.Subscript) and node.slice.lineno == node.slice.end_lineno:
            s = node.slice
            k = s.value if isinstance(s, ast.Constant) else (
                -s.operand.value if isinstance(s, ast.UnaryOp) and isinstance(s.op, ast.USub)
                and isinstance(s.operand, ast.Constant) else None)
            if not isinstance(k, int) or isinstance(k, bool):
                continue
            line = lines[s.lineno - 1]
            new = line[:s.col_offset] + str(k + 1 if k >= 0 else k - 1) + line[s.end_col_offset:]
            found.append(Mutant(module, s.lineno, "swapped index", line, new))
    return found


def mutants_of(module: str) -> list[Mutant]:
    """Every candidate one-line mutant of gear_dynamics/``module``."""
    source = (ROOT / "gear_dynamics" / module).read_text()
    tree = ast.parse(source)
    protected = _protected_lines(tree)
    structural = _ast_mutants(module, source, tree)
    # a subscript's constant is also a number token: ``x[0]`` -> ``x[1]`` comes out of both kinds. One
    # changed line is one mutant (counted once, sampled once), named by its AST kind (a swapped index)
    found, seen = [], set()
    for m in structural + _token_mutants(module, source, protected):
        if (m.line, m.after) not in seen:
            seen.add((m.line, m.after))
            found.append(m)
    drawing = _protected_lines(ast.Module([n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
                                           and n.name.endswith(DRAWING)], []))
    return [m for m in found if (m.line not in protected or m.kind == "dropped check") and m.line not in drawing]


def copy_tree(dest: Path) -> None:
    """The tracked files of the tree (what a fresh clone has) into ``dest``."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in files.decode().split("\0"):
        if rel and (ROOT / rel).is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dest / rel)


def run_tests(tree: Path, tests: list[str], timeout: float) -> str:
    """'pass', 'fail' or 'timeout': the test files in ``tree`` (pytest -x)."""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    try:
        # a basetemp of its own: pytest prunes old numbered /tmp/pytest-of-USER folders at start, which on
        # a machine with other pytest runs can be a running session's (its tests then fail at random)
        proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                               "-o", "addopts=", f"--basetemp={tree / '.pytest-tmp'}", *tests], cwd=tree, env=env,
                              capture_output=True, timeout=timeout)
        return "pass" if proc.returncode == 0 else "fail"
    except subprocess.TimeoutExpired:
        return "timeout"


def run_mutant(tree: Path, mutant: Mutant, tests: list[str], timeout: float) -> str:
    """'killed', 'timeout' (killed by the timeout: a hang, or a slow machine) or 'survived': the tests
    in ``tree`` with the mutant applied, then the file restored."""
    path = tree / "gear_dynamics" / mutant.module
    original = path.read_text()
    lines = original.splitlines(keepends=True)
    end = "\n" if lines[mutant.line - 1].endswith("\n") else ""
    lines[mutant.line - 1] = mutant.after + end
    path.write_text("".join(lines))
    try:
        return {"pass": "survived", "fail": "killed", "timeout": "timeout"}[run_tests(tree, tests, timeout)]
    finally:
        path.write_text(original)


def run_module(tree: Path, module: str, ms: list[Mutant], timeout: float, budget: float) -> list[Outcome]:
    """The outcomes of ``module``'s mutants: its tests first without a mutant (if they fail, none is
    run: every mutant would look killed); each mutant's timeout is at least 3 x that clean run's time,
    so a loaded machine does not pass for a hang; mutants after ``budget`` s are not run."""
    t_module = time.monotonic()
    clean = run_tests(tree, MODULES[module], timeout)
    if clean != "pass":
        print(f"{module}: its tests {'fail' if clean == 'fail' else 'time out'} without a mutant "
              f"({' '.join(MODULES[module])}); skipped", flush=True)
        return [Outcome(x, "not run", 0.0) for x in ms]
    timeout = max(timeout, 3 * (time.monotonic() - t_module))
    out = []
    for x in ms:
        if time.monotonic() - t_module > budget:
            out.append(Outcome(x, "not run", 0.0))
            continue
        t0 = time.monotonic()
        status = run_mutant(tree, x, MODULES[module], timeout)
        out.append(Outcome(x, status, time.monotonic() - t0))
        print(f"{status:8s} {time.monotonic() - t0:5.1f} s  {module}:{x.line} {x.kind}: {x.after.strip()}", flush=True)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--modules", nargs="*", help="module names (stem or path under gear_dynamics/); default: all")
    p.add_argument("--per-module", type=int, default=7, help="mutants sampled per module (default 7)")
    p.add_argument("--seed", type=int, default=21, help="sample seed: another seed, another set")
    p.add_argument("--budget", type=float, default=240.0, help="seconds per module at most (default 240)")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds per mutant's test run (default 120)")
    p.add_argument("--target", type=float, default=0.9, help="killed fraction that passes (default 0.9)")
    p.add_argument("--list", action="store_true", help="print the sampled mutants, run nothing")
    p.add_argument("--json", help="write the outcomes to this file")
    args = p.parse_args(argv)
    chosen = [m for m in MODULES if not args.modules or Path(m).stem in args.modules or m in args.modules]
    # a module's sample depends on the seed and the module only (not on which other modules are chosen)
    sample = {m: sorted(random.Random(f"{args.seed}:{m}").sample(c, min(args.per_module, len(c))),
                        key=lambda x: x.line) for m in chosen for c in [mutants_of(m)]}
    if args.list:
        for m, ms in sample.items():
            for x in ms:
                print(f"{m}:{x.line} {x.kind}: {x.after.strip()}")
        return 0
    outcomes: list[Outcome] = []
    with tempfile.TemporaryDirectory(prefix="gear-mutants-") as tmp:
        tree = Path(tmp)
        copy_tree(tree)
        for module, ms in sample.items():
            outcomes += run_module(tree, module, ms, args.timeout, args.budget)
    run = [o for o in outcomes if o.status != "not run"]
    killed = sum(o.status in ("killed", "timeout") for o in run)
    timeouts = sum(o.status == "timeout" for o in run)
    fraction = killed / len(run) if run else 0.0
    print(f"killed {killed} of {len(run)} mutants ({100 * fraction:.1f} %; {timeouts} by the timeout); "
          f"{len(outcomes) - len(run)} not run (budget); seed {args.seed}, {args.per_module} per module")
    if args.json:
        Path(args.json).write_text(json.dumps([dict(asdict(o.mutant), status=o.status, seconds=round(o.seconds, 1))
                                               for o in outcomes], indent=1))
    return 0 if fraction >= args.target else 1


if __name__ == "__main__":
    sys.exit(main())
