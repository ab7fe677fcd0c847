"""tools/mutation_check.py's candidates: one changed line is one mutant.

A constant subscript (``x[0]``, ``x[-1]``) is both a number token and an index, and the two kinds
changed it the same way (0 -> 1, -1 -> -2): 72 of the 924 candidates were such twins, so a sample
could draw one line twice and count its kill (or its survival) twice.
"""
import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("mutation_check", ROOT / "tools" / "mutation_check.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("mutation_check", mod)       # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_each_changed_line_is_one_candidate_named_by_its_kind():
    mc = _tool()
    for module in mc.MODULES:
        found = mc.mutants_of(module)
        assert len({(m.line, m.after) for m in found}) == len(found), module
    tail = [m for m in mc.mutants_of("hil/drive_input.py") if "s.stamp < self._stamps[-2]" in m.after]
    assert [m.kind for m in tail] == ["swapped index"]
