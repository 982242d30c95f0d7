"""The README's generated blocks: result tables written from ``results/``, never typed.

A block is the text between ``<!-- BEGIN generated:NAME -->`` and
``<!-- END generated:NAME -->``. :func:`blocks` renders every block from the
files ``heavecomp reproduce`` and ``heavecomp compare`` write (and the drive's
arithmetic from the code); :func:`update` rewrites them in a README, and
``heavecomp readme --check`` (and a test) fail when the README and the results
disagree.
"""

from __future__ import annotations

import re
from pathlib import Path

from heavecomp._validation import HeavecompInputError
from heavecomp.controllers import names

__all__ = ["blocks", "update", "REPRODUCE_CONTROLLERS"]

#: The controllers of Tables 1-2 (what ``heavecomp reproduce`` runs), in column order: the
#: registry's "bench" tag (:func:`heavecomp.controllers.names`).
REPRODUCE_CONTROLLERS = names("bench")

_BLOCK = re.compile(r"<!-- BEGIN generated:(?P<name>[\w-]+) -->\n(?P<body>.*?)\n?"
                    r"<!-- END generated:(?P=name) -->", re.S)


def _csv(path: Path) -> list[dict[str, str]]:
    from heavecomp.reporting import read_csv

    if not path.is_file():
        raise HeavecompInputError(
            f"{path} is missing: run 'heavecomp reproduce' (and 'heavecomp compare') first")
    return read_csv(path)


def _sweep_table(rows: list[dict[str, str]]) -> str:
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    delays = sorted({float(r["delay_s"]) for r in rows})
    head = ["tau [s]", *ctrls]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for d in delays:
        vals = {r["controller"]: float(r["mean_pct"]) for r in rows if float(r["delay_s"]) == d}
        out.append("| " + " | ".join([f"{d:g}", *(f"{vals[c]:.1f}" for c in ctrls)]) + " |")
    return "\n".join(out)


def _robustness_table(rows: list[dict[str, str]]) -> str:
    import numpy as np

    head = ["model error", "controller", "mean Pc S1-S6 [%]", "worst [%]", "stable",
            "delay margin [s]", "time at a limit [%]"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for v in dict.fromkeys(r["variant"] for r in rows):
        for c in dict.fromkeys(r["controller"] for r in rows):
            sel = [r for r in rows if r["variant"] == v and r["controller"] == c]
            acc = [float(r["accuracy_pct"]) for r in sel]
            lim = [float(r["limit_fraction"]) for r in sel]
            out.append("| " + " | ".join([
                v, c, f"{np.mean(acc):.1f}", f"{np.min(acc):.1f}",
                "yes" if sel[0]["stable"] == "True" else "NO",
                f"{float(sel[0]['delay_margin_s']):.2f}", f"{100 * np.mean(lim):.1f}",
            ]) + " |")
    return "\n".join(out)


def blocks(results: Path) -> dict[str, str]:
    """Every generated block's text, from the results folder ``results``."""
    from heavecomp.experiments import COMPARE_CONTROLLERS
    from heavecomp.hydraulics import HydraulicWinch
    from heavecomp.reporting import markdown_table

    out = {"drive": HydraulicWinch().arithmetic().markdown()}
    t1, t2 = _csv(results / "table1.csv"), _csv(results / "table2.csv")
    out["table1"] = markdown_table(t1, "speed", REPRODUCE_CONTROLLERS)
    out["table2"] = markdown_table(t2, "displacement", REPRODUCE_CONTROLLERS)
    cmp = results / "compare"
    rows = _csv(cmp / "compare.csv")
    out["compare-speed"] = markdown_table(rows, "speed", COMPARE_CONTROLLERS)
    out["compare-displacement"] = markdown_table(rows, "displacement", COMPARE_CONTROLLERS)
    out["delay-sweep"] = _sweep_table(_csv(cmp / "delay_sweep.csv"))
    out["robustness"] = _robustness_table(_csv(cmp / "robustness.csv"))
    out["bench"] = _bench_table(results / "bench.json")
    out["controllers"] = _controller_table()
    out["operability"] = _operability_table(results / "operability" / "summary.json")
    return out


def _operability_table(path: Path) -> str:
    """The shipped diagram's study (``heavecomp operability --method both``): operability
    per controller and heading, and how the spectral and time-domain methods compared."""
    import json

    if not path.is_file():
        raise HeavecompInputError(
            f"{path} is missing: run 'heavecomp operability --method both --out"
            f" {path.parent}' first")
    s = json.loads(path.read_text(encoding="utf-8"))
    heads = s["headings_deg"]
    lines = ["| controller | overall [%] | " + " | ".join(f"{h:g} deg" for h in heads) + " |",
             "|---|---|" + "---|" * len(heads)]
    for c in s["controllers"]:
        per = s["per_heading_pct"][c]
        lines.append(f"| `{c}` | {s['operability_pct'][c]:.1f} | "
                     + " | ".join(f"{per[f'{h:g}']:.1f}" for h in heads) + " |")
    cmp = s.get("comparison", {})
    lines += ["", f"{s['combinations']} combinations ({s['cells']} cells x"
              f" {len(heads)} headings x {len(s['controllers'])} controllers), {s['mode']} mode;"
              f" {s['runs']} time-domain runs ({s['seeds']} seed each) verified the spectral"
              f" screening near each criterion's limit and on a random sample: the verdicts"
              f" agree in {cmp.get('verdicts_agree', 0)} of {cmp.get('verified', 0)}"
              f" ({cmp.get('agree_pct', float('nan')):.1f} %); residual Hs spectral/time"
              f" median {cmp.get('residual_hs_ratio_median', float('nan')):.2f}"
              f" (10-90 %: {cmp.get('residual_hs_ratio_p10', float('nan')):.2f}-"
              f"{cmp.get('residual_hs_ratio_p90', float('nan')):.2f}). {s['period_note']}."
              f" Study wall time {s['wall_s']:.0f} s."]
    from collections import Counter

    flips = Counter((d["controller"], d["spectral"], d["time"])
                    for d in s.get("disagreements_list", []) if d["what"] == "verdict")
    if flips:
        lines += ["", "Where the verdicts differ (spectral -> time domain, combinations):", ""]
        lines += [f"- `{c}`: {a} -> {b}: {n}" for (c, a, b), n in flips.most_common()]
    return "\n".join(lines)


def _controller_table() -> str:
    """Every registered controller and what it is (:data:`heavecomp.controllers.CONTROLLERS`)."""
    from heavecomp.controllers import CONTROLLERS, LIVE_CONTROLLERS

    lines = ["| name | what | runs live |", "|---|---|---|"]
    for name, c in CONTROLLERS.items():
        needs = ("the true spectrum" if c.reference.needs_sea
                 else "the true future" if c.needs_future else "")
        live = "yes" if name in LIVE_CONTROLLERS else f"no (needs {needs})"
        lines.append(f"| `{name}` | {c.description} | {live} |")
    return "\n".join(lines)


def _bench_table(path: Path) -> str:
    import json

    from heavecomp.bench.suite import headline

    if not path.is_file():
        raise HeavecompInputError(f"{path} is missing: run 'heavecomp bench --out {path.parent}'")
    result = json.loads(path.read_text(encoding="utf-8"))
    lines = [f"Measured on {result['cpu']} (BLAS threads: {result['blas_threads']}), all"
             f" figures in one run of {result['suite_wall_s']:.0f} s:", "",
             "| figure | value | target | met |", "|---|---|---|---|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |"
              for row in headline(result)]
    return "\n".join(lines)


def update(text: str, rendered: dict[str, str]) -> str:
    """``text`` with each generated block replaced by ``rendered[name]``."""
    found = set()

    def sub(m: re.Match[str]) -> str:
        name = m.group("name")
        if name not in rendered:
            raise HeavecompInputError(f"README block 'generated:{name}' has no generator")
        found.add(name)
        return (f"<!-- BEGIN generated:{name} -->\n{rendered[name]}\n"
                f"<!-- END generated:{name} -->")

    new = _BLOCK.sub(sub, text)
    missing = set(rendered) - found
    if missing:
        raise HeavecompInputError(
            f"README lacks the generated block(s) {', '.join(sorted(missing))}")
    return new
