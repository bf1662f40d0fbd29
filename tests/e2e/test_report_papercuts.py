"""The report's figures and HTML page, on points a reader of real reports tripped over: the suptitle
of a one-condition figure, the median of a planning-time box, outcome colours that stay put from one
report to the next, the outcome figure's name, and the Details table at 800 px."""

import json
import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_hex, to_rgb

from benchbin.report import figures
from benchbin.report.build import FIGURE_CAPTIONS, ReportOptions, build_report
from benchbin.report.html import CSS, markdown_to_html
from benchbin.types import REASONS
from synthetic_run import make_run


@pytest.fixture
def drawn(monkeypatch):
    """The figures the report builds, as matplotlib figures (``_png`` hands them over unsaved)."""
    out = []

    def keep(fig):
        out.append(fig)
        return b"\x89PNG"

    monkeypatch.setattr(figures, "_png", keep)
    yield out
    import matplotlib.pyplot as plt

    for fig in out:
        plt.close(fig)


def _renderer(fig):
    fig.canvas.draw()  # runs the constrained layout, as saving does
    return fig.canvas.get_renderer()


def _inside(box, fig) -> bool:
    return box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height


# 1. the suptitle of a one-condition figure lies inside the figure, above the panel's title


def _suptitled(figs):
    return {f.get_suptitle(): f for f in figs if f.get_suptitle()}


@pytest.mark.parametrize("conditions", [(("heap5", 5, 4),), (("heap5", 5, 3), ("heap10", 10, 3))])
def test_the_suptitles_lie_inside_their_figures(drawn, tmp_path, conditions):
    run = make_run(tmp_path / "r", {"a": 0.4, "b": 0.7}, conditions=conditions)
    build_report([run], ReportOptions(bootstrap=50, permutations=50))
    titled = _suptitled(drawn)
    assert {" ".join(t.split()) for t in titled} == {
        "Precision-recall of q against the outcome",
        "Clearance: mean fraction removed after each attempt",
    }
    for text, fig in titled.items():
        r = _renderer(fig)
        sup = fig._suptitle.get_window_extent(r)
        assert _inside(sup, fig), (text, sup, fig.bbox)
        for ax in fig.axes:  # the constrained layout made room for every line of it
            assert ax.title.get_window_extent(r).y1 <= sup.y0 + 0.5, text
        if len(conditions) > 1:
            assert "\n" not in text  # wide enough: one line, as before


# 2. the median of every planning-time box stands out from the box


def _contrast(a, b) -> float:
    def lum(c):
        lin = [x / 12.92 if x <= 0.04045 else ((x + 0.055) / 1.055) ** 2.4 for x in to_rgb(c)]
        return 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]

    hi, lo = sorted((lum(a), lum(b)), reverse=True)
    return (hi + 0.05) / (lo + 0.05)


def test_every_median_line_contrasts_with_its_box(drawn):
    labels = [f"p{i}" for i in range(10)]  # every colour of the policy palette
    rng = np.random.default_rng(0)
    attempts = pd.DataFrame(
        [
            {"run": "r", "policy": lab, "plan_time_s": float(t)}
            for i, lab in enumerate(labels)
            for t in rng.lognormal(np.log(0.01 * (i + 1)), 0.3, 9)
        ]
    )
    figures.plan_time_figure(attempts, labels, lambda run, pol: pol)
    (fig,) = drawn
    (ax,) = fig.axes
    boxes = [p for p in ax.patches if p.get_facecolor()[3] > 0]
    assert len(boxes) == len(labels)
    for k, (lab, box) in enumerate(zip(labels, boxes)):
        med = np.median(attempts.loc[attempts["policy"] == lab, "plan_time_s"])
        (line,) = [
            ln
            for ln in ax.lines
            if len(ln.get_ydata()) == 2
            and np.allclose(ln.get_ydata(), med)
            and np.allclose(np.mean(ln.get_xdata()), k + 1)
        ]
        face = box.get_facecolor()
        assert to_hex(line.get_color()) != to_hex(face), lab
        assert _contrast(line.get_color(), face) >= 3.0, (lab, line.get_color(), to_hex(face))


# 3. one colour per outcome, whatever outcomes a report has


def _bar_colours(fig) -> dict[str, str]:
    (ax,) = fig.axes
    return {c.get_label(): to_hex(c.patches[0].get_facecolor()) for c in ax.containers}


def _rows(*reason_sets):
    return [
        {"condition": "heap5", "label": f"p{i}", "reasons": {r: 1 + j for j, r in enumerate(rs)}}
        for i, rs in enumerate(reason_sets)
    ]


def test_every_outcome_has_one_fixed_colour_and_success_is_green():
    assert set(figures.OUTCOME_COLOURS) == set(REASONS)
    assert len(set(figures.OUTCOME_COLOURS.values())) == len(REASONS)  # distinct
    r, g, b = to_rgb(figures.OUTCOME_COLOURS["success"])
    assert g > 1.5 * r and g > 1.5 * b  # green
    for reason, colour in figures.OUTCOME_COLOURS.items():
        if reason != "success":
            r, g, b = to_rgb(colour)
            assert not (g > 1.3 * r and g > 1.3 * b), reason  # no failure reason looks like success
    assert figures.outcome_colour("some_backend_reason") == figures.outcome_colour("some_backend_reason")
    assert figures.outcome_colour("some_backend_reason") not in figures.OUTCOME_COLOURS.values()


@pytest.mark.parametrize(
    "reason_sets",
    [
        [("success",), ("no_grasp", "success")],
        [("missed", "slipped", "success")],
        [("collision", "epsilon_below_threshold", "no_grasp", "success"), ("load_not_held", "missed")],
        [tuple(REASONS)],
        [("policy_error", "invalid_grasp")],
    ],
)
def test_the_outcome_figure_colours_each_outcome_the_same_in_every_report(drawn, reason_sets):
    figures.outcome_figure(_rows(*reason_sets))
    (fig,) = drawn
    colours = _bar_colours(fig)
    assert set(colours) == {r for rs in reason_sets for r in rs}
    for reason, colour in colours.items():
        assert colour == to_hex(figures.OUTCOME_COLOURS[reason]), reason
    if "success" in colours:
        assert colours["success"] == "#2ca02c"


# 4. the outcome figure is named for what it shows: every outcome, success included


def test_the_outcome_figure_is_named_for_what_it_shows(drawn, tmp_path):
    run = make_run(tmp_path / "r", {"a": 0.4, "b": 0.7}, conditions=(("heap5", 5, 4),))
    rep = build_report([run], ReportOptions(bootstrap=50, permutations=50))
    assert "figures/outcomes.png" in rep.figures and "figures/failures.png" not in rep.figures
    (fig,) = [f for f in drawn if f.axes and f.axes[0].get_title() == figures.OUTCOME_TITLE]
    assert "success" in _bar_colours(fig)  # it shows successes too, so not "failure reasons"
    caption = FIGURE_CAPTIONS["figures/outcomes.png"]
    assert caption.startswith(figures.OUTCOME_TITLE) and "Failure reasons" not in caption
    assert f"![{caption}](figures/outcomes.png)" in rep.markdown


# 5. the Details table at 800 px

DETAILS_MD = """## Details

| Condition | Policy | Trials | Attempts | No grasp | Successes | Success % (Wilson) | Mean plan s | Trial errors | Outcomes |
|---|---|---|---|---|---|---|---|---|---|
| heap10 | dexnet-2.1-onpolicy | 30 | 160 | 4 | 81 | 50.6 [43.0, 58.3] | 0.731 | 0 | collision 9, missed 40, no_grasp 4, slipped 26, success 81 |
| heap10 | force-closure | 30 | 170 | 0 | 80 | 47.1 [39.7, 54.6] | 0.029 | 0 | missed 30, slipped 60, success 80 |
"""


def test_tables_scroll_sideways_and_numbers_do_not_wrap():
    page = markdown_to_html(DETAILS_MD, {}, "t")
    assert re.search(r"\.table-scroll\s*\{[^}]*overflow-x:\s*auto", CSS)
    assert re.search(r"td\.num\s*\{[^}]*white-space:\s*nowrap", CSS)
    assert '<div class="table-scroll"><table>' in page and "</table></div>" in page
    for value in ("30", "160", "50.6 [43.0, 58.3]", "0.731", "47.1 [39.7, 54.6]"):
        assert f'<td class="num">{value}</td>' in page, value
    assert '<td class="num">missed 30, slipped 60, success 80</td>' not in page


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


MEASURE = """<script>
const lines = el => { const r = document.createRange(); r.selectNodeContents(el);
  return new Set([...r.getClientRects()].map(b => Math.round(b.top))).size; };
const out = {page: document.documentElement.scrollWidth, view: window.innerWidth, wrapped: [], scrolls: []};
for (const td of document.querySelectorAll("td")) {
  if (!td.classList.contains("long") && lines(td) > 1) out.wrapped.push(td.textContent); }
for (const d of document.querySelectorAll(".table-scroll")) out.scrolls.push(d.scrollWidth > d.clientWidth);
const pre = document.createElement("pre"); pre.id = "measured"; pre.textContent = JSON.stringify(out);
document.body.appendChild(pre);
</script>"""


def test_the_details_table_is_readable_at_800_px(tmp_path):
    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium on this machine (Debian: apt-get install -y chromium)")
    page = markdown_to_html(DETAILS_MD, {}, "t").replace("</body>", MEASURE + "</body>")
    (tmp_path / "p.html").write_text(page)
    res = subprocess.run(
        [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=800,1000",
            "--dump-dom",
            (tmp_path / "p.html").as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    m = re.search(r'<pre id="measured">(.*?)</pre>', res.stdout)
    assert m, res.stderr[-2000:]
    got = json.loads(m.group(1).replace("&quot;", '"'))
    assert got["view"] == 800
    assert got["page"] <= 800  # the page itself does not scroll sideways: the table's box does
    assert got["wrapped"] == []  # no number and no policy name broken over two lines
    assert got["scrolls"] == [True]
