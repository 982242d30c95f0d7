"""The operability report: self-contained HTML, PNG figures, and a real headless browser.

The study is synthetic (:func:`synthetic_result`): a seeded 4 x 5 scatter diagram whose
figures grow with Hs and vary with heading and controller, judged by the real
:class:`~heavecomp.operability.criteria.Criteria`, so that the verdicts, limiting
criteria and disagreements look like a study's without running one.
"""

from __future__ import annotations

import base64
import math
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from heavecomp import __version__
from heavecomp._validation import HeavecompInputError
from heavecomp.operability.criteria import Criteria
from heavecomp.operability.report import FIGURE_NAMES, write_report
from heavecomp.operability.scatter import ScatterDiagram
from heavecomp.operability.study import FIGURES, ROW_FIELDS, CellVerdict, StudyResult

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
IMG_SRC = re.compile(r"<img\b[^>]*\bsrc=\"([^\"]*)\"", re.S)
LINKS = re.compile(r"\b(?:src|href)\s*=\s*[\"']?([^\"'\s>]*)", re.I)


def _figures(rng: np.random.Generator, hs: float, tp: float, heading: float, k: int
             ) -> dict[str, float]:
    """Plausible run figures: worse with Hs, near beam seas and for controller k = 0."""
    beam = 1.0 + 0.6 * abs(math.sin(math.radians(heading)))
    res = 0.022 * hs * beam * (1.25 - 0.25 * k) * (1.0 + 2.0 / tp)
    stroke = 0.55 * hs * beam * rng.uniform(0.9, 1.1)
    return {"residual_hs_m": res, "peak_residual_m": 0.85 * res * rng.uniform(0.9, 1.1),
            "end_stop_fraction": 0.0 if stroke < 2.9 else 0.01,
            "relief_fraction": 0.0005 * hs * beam / 2.0,
            "max_speed_fraction": stroke * 2.0 * math.pi / tp / 1.0416,
            "max_stroke_m": stroke, "accuracy": 0.9 - 0.02 * hs}


def _row(method: str, ctrl: str, heading: float, cell: tuple, seed: int,
         fig: dict[str, float]) -> dict:
    i, j, hs, tp, p = cell
    row = {"run_id": f"{method[0]}-{ctrl}-{heading:g}-{i}-{j}-{seed}", "study_id": "0badcafe",
           "method": method,
           "controller": ctrl, "mode": "displacement", "heading_deg": heading, "hs_m": hs,
           "tp_s": tp, "i_hs": i, "j_period": j, "probability": p, "seed": seed,
           "duration_s": 300.0, **fig, "wall_s": 0.01}
    assert tuple(row) == ROW_FIELDS
    return row


def synthetic_result(n_headings: int = 3, method: str = "both", seed: int = 7,
                     controllers: tuple[str, ...] = ("pid-smith-ar", "recommended"),
                     ) -> StudyResult:
    """A small, seeded StudyResult: 4 x 5 cells (one of probability 0), as a study fills it.

    ``both`` verifies the cells near a limit (margin in [0.6, 1.6]) with 2 seeds each;
    ``spectral`` leaves the time rows, disagreements and series empty.
    """
    rng = np.random.default_rng(seed)
    counts = rng.integers(1, 60, size=(4, 5)).astype(float)
    counts[3, 0] = 0.0  # steep high seas: never observed
    scatter = ScatterDiagram.from_counts([1.0, 2.0, 3.0, 4.0], [6.0, 8.0, 10.0, 12.0, 14.0],
                                         "tp", counts, name="synthetic 4x5",
                                         source="tests/test_report.py (seeded counts)")
    criteria = Criteria()
    headings = tuple(float(h) for h in np.linspace(0.0, 360.0, n_headings, endpoint=False))
    cells_in = [(c.i, c.j, c.hs, c.period, c.probability) for c in scatter.cells()
                if c.probability > 0.0]
    spectral, time_rows, cells, disagreements = [], [], [], []
    per_heading: dict[str, dict[float, float]] = {c: {} for c in controllers}
    for k, ctrl in enumerate(controllers):
        for h in headings:
            for cell in cells_in:
                i, j, hs, tp, p = cell
                fig = _figures(rng, hs, tp, h, k)
                spectral.append(_row("spectral", ctrl, h, cell, 0, fig))
                sv = criteria.evaluate(fig)
                margin = max(sv.margins.values())
                verdict, source, time_ok = sv, "spectral", None
                if method == "both" and 0.6 <= margin <= 1.6:
                    runs = []
                    for s in range(2):
                        noisy = {f: v * float(rng.lognormal(0.08, 0.15)) for f, v in fig.items()}
                        runs.append(noisy)
                        time_rows.append(_row("time", ctrl, h, cell, s, noisy))
                    verdict, source = criteria.evaluate_cell(runs), "time"
                    time_ok = verdict.ok
                    worst = max(r["peak_residual_m"] for r in runs)
                    if verdict.ok != sv.ok or abs(worst / fig["peak_residual_m"] - 1) > 0.3:
                        disagreements.append({
                            "controller": ctrl, "heading_deg": h,
                            "cell": f"Hs {hs:g} m, Tp {tp:g} s", "figure": "peak_residual_m",
                            "spectral": fig["peak_residual_m"], "time": worst,
                            "verdicts": f"{sv.ok} / {verdict.ok}"})
                cells.append(CellVerdict(ctrl, h, i, j, hs, tp, p, verdict.ok,
                                         verdict.limiting, source, sv.ok, time_ok,
                                         max(verdict.margins.values())))
            per_heading[ctrl][h] = 100.0 * sum(c.probability for c in cells if c.operable
                                               and c.controller == ctrl and c.heading_deg == h)
    t = np.arange(0.0, 200.0, 0.1)
    series = [] if method == "spectral" else [
        {"controller": ctrl, "heading_deg": headings[-1], "hs": 2.0, "tp": 10.0, "seed": 0,
         "t": t, "residual": 0.03 * (1 + k) * np.sin(2 * np.pi * t / 10.0)
         + 0.01 * rng.standard_normal(t.size)}
        for k, ctrl in enumerate(controllers)] + [
        {"controller": controllers[0], "heading_deg": headings[0], "hs": 3.0, "tp": 8.0,
         "t": t, "residual": 0.05 * np.sin(2 * np.pi * t / 8.0)}]
    assert all(set(r) == set(ROW_FIELDS) and set(FIGURES) <= set(r) for r in spectral)
    return StudyResult(
        controllers=controllers, headings_deg=headings, mode="displacement", method=method,
        seeds=2, duration=300.0, scatter=scatter, criteria=criteria,
        rig={"source": "built-in", "winch": {"stroke": 3.0, "max_speed": 1.0416},
             "loop": {"dead_time": 0.5, "plant": "orifice", "end_stop": True}},
        period_note="periods are Tp as given (no conversion)", spectral=spectral,
        time=time_rows, cells=cells,
        operability_pct={c: float(np.mean(list(per_heading[c].values()))) for c in controllers},
        per_heading_pct=per_heading, disagreements=disagreements, series=series,
        runs=len(time_rows), reused_runs=min(3, len(time_rows)), wall_s=1.234,
        version=__version__)


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, StudyResult]:
    result = synthetic_result()
    return write_report(result, tmp_path_factory.mktemp("report") / "study"), result


# -- the file ------------------------------------------------------------------------------
def test_synthetic_study_exercises_the_report() -> None:
    r = synthetic_result()
    assert {c.operable for c in r.cells} == {True, False}
    assert {c.source for c in r.cells} == {"spectral", "time"}
    assert len({c.limiting for c in r.cells if not c.operable}) >= 2
    assert r.time and r.disagreements and r.series


def test_report_is_self_contained(report: tuple[Path, StudyResult]) -> None:
    path, _ = report
    text = path.read_text(encoding="utf-8")
    assert path.name == "report.html" and text.startswith("<!DOCTYPE html>")
    links = LINKS.findall(text)
    assert links, "the checker must see the report's src and href attributes"
    for link in links:
        assert not link.lower().startswith(("http:", "https:", "//", "file:")), link
        assert link.startswith(("data:image/png;base64,", "#")), link
    assert "<link" not in text and "url(" not in text and "@import" not in text
    assert re.search(r"<script\b[^>]*\bsrc", text) is None
    srcs = IMG_SRC.findall(text)
    names = re.findall(r'data-figure="([^"]+)"', text)
    meta = re.search(r'<meta name="heavecomp-figures" content="(\d+)">', text)
    assert meta and int(meta.group(1)) == len(srcs) == len(names) == len(FIGURE_NAMES)
    assert names == list(FIGURE_NAMES)
    for name, src in zip(names, srcs, strict=True):
        data = base64.b64decode(src.removeprefix("data:image/png;base64,"), validate=True)
        assert data.startswith(PNG_SIGNATURE), name
        assert (path.parent / "figures" / f"{name}.png").read_bytes() == data, name


def test_report_holds_the_study(report: tuple[Path, StudyResult]) -> None:
    path, r = report
    text = path.read_text(encoding="utf-8")
    for needle in (f"heavecomp {__version__}", "method", "both", "displacement",
                   "reused runs", "1.23 s", r.period_note, "[criteria]",
                   "max_peak_residual = 0.25", "[winch]", "dead_time = 0.5",
                   "synthetic 4x5", "overall (mean of controllers)",
                   f"Disagreements ({len(r.disagreements)})", "worst heading"):
        assert needle in text, needle
    for ctrl, pct in r.operability_pct.items():
        assert f"<td class=l>{ctrl}</td><td>{pct:.4g}</td>" in text
    assert not list(path.parent.rglob("*.tmp*")), "a temporary file was left behind"


def test_spectral_only_study_leaves_out_the_comparison(tmp_path: Path) -> None:
    r = synthetic_result(method="spectral")
    text = write_report(r, tmp_path).read_text(encoding="utf-8")
    names = re.findall(r'data-figure="([^"]+)"', text)
    assert names == ["operability_polar", "operability_map", "limiting_map"]
    assert '<meta name="heavecomp-figures" content="3">' in text
    assert "No cell was run by both methods (method spectral)" in text
    assert "No time series were kept" in text
    assert sorted(p.stem for p in (tmp_path / "figures").glob("*.png")) == sorted(names)


def test_twelve_headings_two_controllers_fit_the_page(tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    r = synthetic_result(n_headings=12)
    write_report(r, tmp_path)
    img = mpimg.imread(tmp_path / "figures" / "operability_map.png")
    # 6 headings a row, 2 rows per controller: about 1360 px wide at 100 dpi, each panel
    # over 200 px, so that the page shows it at (nearly) full size with 7-8 pt labels
    assert 1100 <= img.shape[1] <= 1450 and img.shape[0] > img.shape[1] * 0.6


def test_unwritable_folder_is_one_clear_error(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with pytest.raises(HeavecompInputError, match="cannot create"):
        write_report(synthetic_result(), blocker / "out")


# -- a real browser ------------------------------------------------------------------------
def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which(
        "google-chrome")
    if exe is None:
        pytest.skip("headless chromium is not installed (apt-get install chromium); "
                    ".ci/run installs it")
    return exe


def _browse(exe: str, page: Path, work: Path, *args: str) -> subprocess.CompletedProcess:
    """Run headless chromium on ``page`` with console logging to stderr."""
    work.mkdir(parents=True, exist_ok=True)
    cmd = [exe, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
           "--no-first-run", f"--user-data-dir={work / 'profile'}",
           "--enable-logging=stderr", "--v=0", *args, page.resolve().as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)


def _console(stderr: str) -> list[str]:
    """The console messages and uncaught errors in chromium's log (any level)."""
    return [ln for ln in stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]


def _images_ok(dom: str) -> int | None:
    m = re.search(r'<body[^>]*\bdata-images-ok="(\d+)"', dom)
    return int(m.group(1)) if m else None


def test_report_renders_in_headless_chromium(report: tuple[Path, StudyResult],
                                             tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    exe = _chromium()
    path, _ = report
    shot = tmp_path / "report.png"
    t0 = time.perf_counter()
    run = _browse(exe, path, tmp_path, f"--screenshot={shot}", "--window-size=1400,3000")
    t_shot = time.perf_counter() - t0
    assert run.returncode == 0, run.stderr[-2000:]
    assert _console(run.stderr) == []
    img = mpimg.imread(shot)
    assert img.shape[:2] == (3000, 1400)
    grey = img[..., :3].mean(axis=2)
    assert float(grey.std()) > 0.05, "the screenshot is blank"
    assert float((grey < 0.9).mean()) > 0.05, "the screenshot is (nearly) all white"

    t0 = time.perf_counter()
    run = _browse(exe, path, tmp_path, "--dump-dom")
    t_dom = time.perf_counter() - t0
    assert run.returncode == 0, run.stderr[-2000:]
    assert _console(run.stderr) == []
    assert _images_ok(run.stdout) == len(FIGURE_NAMES)
    print(f"chromium: screenshot {t_shot:.2f} s, dump-dom {t_dom:.2f} s")


def test_the_browser_check_sees_a_broken_page(tmp_path: Path) -> None:
    """The checks above are not vacuous: a broken image and a script error are caught."""
    exe = _chromium()
    good = base64.b64encode((Path(__file__).parent.parent / "docs" / "img"
                             / "compare.png").read_bytes()).decode()
    page = tmp_path / "broken.html"
    text = (Path(write_report(synthetic_result(method="spectral"), tmp_path / "r"))
            .read_text(encoding="utf-8"))
    text = text.replace(IMG_SRC.findall(text)[0], "data:image/png;base64,iVBORw0KGgoAAAAbroken")
    text = text.replace("</body>", f'<img src="data:image/png;base64,{good}" alt="extra">'
                        "<script>notAFunction();</script></body>")
    page.write_text(text, encoding="utf-8")
    run = _browse(exe, page, tmp_path, "--dump-dom")
    assert run.returncode == 0, run.stderr[-2000:]
    assert _images_ok(run.stdout) == 3  # 3 figures - 1 broken + 1 extra
    log = _console(run.stderr)
    assert any("figure did not render: operability_polar" in ln for ln in log), log
    assert any("Uncaught ReferenceError" in ln for ln in log), log
