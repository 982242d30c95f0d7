"""Controller names are listed in one place: the registry (issue 18, item 4).

Every list of controllers (AHC-Bench's, what ``reproduce`` reports, what the studies
compare, the live set, the help texts) comes from :mod:`heavecomp.controllers`
(:func:`~heavecomp.controllers.names` and the presets' tags). This scans the package's
source for hand-written lists of two or more registered names anywhere else: tuple,
list, set and dict literals, comma-joined strings ("pid-smith-ar,recommended"), and
lists in prose, in docstrings, help texts and comments ("``pid``, ``pid-smith``",
"pid-smith-ar and recommended"). A single name (a default, an example, a sentence
about one controller) is fine.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

from heavecomp.controllers import CONTROLLERS

SRC = Path(__file__).resolve().parents[1] / "src" / "heavecomp"
REGISTRY = SRC / "controllers.py"
NAMES = frozenset(CONTROLLERS)

# a name, bare or in quotes or backticks, not part of a longer name
_NAME = "|".join(sorted((re.escape(n) for n in NAMES), key=len, reverse=True))
_ONE = rf"(?<![\w-])[`'\"]{{0,2}}(?:{_NAME})[`'\"]{{0,2}}(?![\w-])"
#: two names one after the other, joined as in a list: ", ", " and ", " or ", ", and "
PROSE_LIST = re.compile(rf"{_ONE}(?:\s*,\s*(?:and\s+|or\s+)?|\s+(?:and|or)\s+){_ONE}")


def _literal_lists(tree: ast.AST) -> list[tuple[int, list[str]]]:
    """(line, names) of each tuple, list, set or dict literal holding two or more names."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Tuple | ast.List | ast.Set):
            items = node.elts
        elif isinstance(node, ast.Dict):
            items = [k for k in node.keys if k is not None]
        else:
            continue
        hits = [e.value for e in items
                if isinstance(e, ast.Constant) and isinstance(e.value, str) and e.value in NAMES]
        if len(hits) >= 2:
            found.append((node.lineno, hits))
    return found


def _texts(source: str, tree: ast.AST) -> list[tuple[int, str]]:
    """(line, text) of every string constant (docstrings, help texts, f-string parts)
    and every comment."""
    out = [(n.lineno, n.value) for n in ast.walk(tree)
           if isinstance(n, ast.Constant) and isinstance(n.value, str)]
    out += [(t.start[0], t.string) for t in tokenize.generate_tokens(io.StringIO(source).readline)
            if t.type == tokenize.COMMENT]
    return out


def hand_lists(path: Path) -> list[str]:
    """Every hand-written list of registered controller names in the module ``path``."""
    source = path.read_text(encoding="utf-8")
    tree = ast.parse(source, str(path))
    rel = path.relative_to(SRC.parent)
    found = [f"{rel}:{line}: literal {hits}" for line, hits in _literal_lists(tree)]
    for line, text in _texts(source, tree):
        joined = [t.strip() for t in text.split(",") if t.strip() in NAMES]
        if len(joined) >= 2:
            found.append(f"{rel}:{line}: comma-joined {joined}")
        elif m := PROSE_LIST.search(text):
            found.append(f"{rel}:{line}: listed in prose {m.group(0)!r}")
    return found


def test_the_scan_finds_each_kind_of_hand_list() -> None:
    # the scanner itself, on a module's text written for it: each kind found, singles not
    text = ('"""Runs ``pid``, ``pid-smith`` and ``oracle``."""\n'
            'A = ("pid", "oracle")\n'
            'B = {"kalman": 1, "wiener": 2}\n'
            'C = "pid-smith-ar,recommended"\n'
            'D = "recommended"  # the default; pid-smith-ar and recommended differ\n'
            'E = f"the {1} oracle is a bound; kalman falls back to ar"\n'
            'F = ["pid-smith-ar-ff", "speed"]\n')
    tree = ast.parse(text)
    assert [h for _, h in _literal_lists(tree)] == [["pid", "oracle"], ["kalman", "wiener"]]
    texts = _texts(text, tree)
    prose = [line for line, t in texts if PROSE_LIST.search(t)]
    joined = [line for line, t in texts
              if len([s for s in t.split(",") if s.strip() in NAMES]) >= 2]
    assert sorted(set(prose)) == [1, 4, 5] and joined == [4]
    # a longer name is not read as a shorter one followed by text
    assert not PROSE_LIST.search("pid-smith-ar-ff, the speed") and not PROSE_LIST.search(
        "the pid-smith loop, speed")


@pytest.mark.parametrize("path", sorted(p for p in SRC.rglob("*.py") if p != REGISTRY),
                         ids=lambda p: str(p.relative_to(SRC)))
def test_no_module_but_the_registry_lists_controller_names(path: Path) -> None:
    found = hand_lists(path)
    assert not found, ("controller names listed by hand (derive them from"
                       " heavecomp.controllers.names(tag) instead):\n" + "\n".join(found))
