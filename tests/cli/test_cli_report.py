"""``adaptctl report DIR`` (issue 12, item 4): the page of a sweep and of a run, opened in
headless Chromium (Debian's ``chromium``; ``.ci/run`` installs it): every figure decodes,
the screenshot is not blank, strings from the files are escaped, other directories refused."""

import base64
import html
import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from adaptctl.analysis.chattering import chattering
from adaptctl.cli import main
from adaptctl.studies.sweep import read_runs, rerun, sweep

SC = "khalil-ex1-known-c"  # Omega: a in [-1.9, 1.9] (slide 26); draws above 1.9 are invalid
FAST = {"T": "10", "dt_save": "0.01"}
CHROMIUM = shutil.which("chromium")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install -y "
    "chromium; .ci/run installs it): the page cannot be opened in a browser")
_IMG_RE = re.compile(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)" alt="([^"]*)">')
#: appended to a copy of the page: after load, how many images decoded (naturalWidth > 0)
_CHECK = """<script>window.addEventListener('load', function () {
var imgs = document.images, good = 0;
for (var i = 0; i < imgs.length; i++) { if (imgs[i].complete && imgs[i].naturalWidth > 0) good++; }
var d = document.createElement('div'); d.id = 'img-check';
d.textContent = 'decoded ' + good + ' of ' + imgs.length; document.body.appendChild(d); });
</script>"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "s"
    res = sweep(SC, random={"a": "uniform(0.2,2.3)"}, n=20, seed=4, overrides=FAST,
                out_dir=out, progress=False, keep_runs=[0])
    return out, res


def _chromium(page, tmp_path, *what):
    return subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
         "--window-size=1200,2000", *what, page.as_uri()],
        capture_output=True, text=True, timeout=120)


def _rendered(page, tmp_path, n_images):
    """Open ``page`` in headless Chromium: every image decodes, the screenshot has figures."""
    from PIL import Image

    probe = tmp_path / "probe.html"
    probe.write_text(page.read_text(encoding="utf-8").replace("</body>", _CHECK + "</body>"),
                     encoding="utf-8")
    dom = _chromium(probe, tmp_path, "--dump-dom").stdout
    assert f'<div id="img-check">decoded {n_images} of {n_images}</div>' in dom
    shot = tmp_path / "shot.png"
    _chromium(page, tmp_path, f"--screenshot={shot}")
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape[:2] == (2000, 1200)
    colours = np.unique(img.reshape(-1, 3), axis=0)
    assert len(colours) > 200  # text alone is a few grey levels; plots add many colours
    return img


def _pngs(text):
    found = [(b64, html.unescape(alt)) for b64, alt in _IMG_RE.findall(text)]
    for b64, _ in found:
        assert base64.b64decode(b64)[:8] == b"\x89PNG\r\n\x1a\n"
    return found


@needs_chromium
def test_the_report_of_a_sweep_shows_definition_metrics_worst_runs_and_failures(
        study, tmp_path, capsys):
    out, res = study
    assert main(["report", str(out)]) == 0
    assert f"wrote {out / 'report.html'}" in capsys.readouterr().out
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "src=\"http" not in text and "<link" not in text  # self-contained
    # the study definition
    assert "uniform(0.2,2.3)" in text and "khalil-ex1-known-c" in text
    t = read_runs(out)
    status = np.array(t.column("status").to_pylist())
    assert (status == "invalid").sum() >= 3 and (status == "ok").sum() >= 10
    # the failures: every invalid run with its message (escaped)
    fail = text.split("<h2>Failures")[1]
    assert f"({(status != 'ok').sum()})" in fail.split("</h2>")[0]
    for r in np.flatnonzero(status != "ok"):
        assert f'<td class="num">{r}</td>' in fail
    assert "Omega" in fail
    # the worst runs by the RMS error: the 3 largest, kept (run 0) or simulated again
    rms = np.asarray(t.column("rms_error_last_10s").to_numpy(zero_copy_only=False))
    worst = [int(r) for r in np.argsort(-np.where(np.isfinite(rms), rms, -1))[:3]]
    for r in worst:
        assert f"<h3>run {r} (a = " in text
    assert text.count("simulated again from study.json") == 3 - (0 in worst)
    # a run simulated again is the run of its row
    r = worst[0]
    again = rerun(out, [r])[r]
    assert again.state("theta_hat.a")[-1] == t.column("theta_hat.a")[r].as_py()
    # the chattering of u, measured on the trajectory (10 ms grid: the save grid)
    ch = chattering(again.t, again.signal("u"), grid=0.01)
    section = text.split(f"<h3>run {r} (a = ")[1].split("<h3>")[0]
    assert "0.01 s grid" in section
    assert f'<td class="num">{ch["total_variation_per_s"]:.6g}</td>' in section
    # figures: the histograms, the scatter against a, one per worst run
    imgs = _pngs(text)
    assert [alt for _, alt in imgs] == ["histograms of the metrics", "metrics against a"] + [
        f"trajectory of run {r}" for r in worst]
    img = _rendered(out / "report.html", tmp_path, len(imgs))
    # the histograms' blue bars (#3572b0) are on the screen, not only text
    blue = np.all(np.abs(img.astype(int) - (53, 114, 176)) < 8, axis=-1)
    assert blue.sum() > 2000


@needs_chromium
def test_the_report_of_a_run_shows_the_scenarios_figure_and_design(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", SC, "--set", "T=10", "--set", "dt_save=0.01", "--out", str(out),
                 "--quiet"]) == 0
    assert main(["report", str(out)]) == 0
    text = (out / "report.html").read_text(encoding="utf-8")
    summary = json.loads((out / "summary.json").read_text())
    assert "the figure of khalil-ex1-known-c, from trajectory.csv" in text
    for k in ("c0", "Omega", "observer_poles", "feedback"):
        assert f"<td>{k}</td>" in text and k in summary["design"]
    assert f"{summary['rms_error_last_10s']:.6g}" in text
    imgs = _pngs(text)
    assert [alt for _, alt in imgs] == ["the scenario's figure"]
    _rendered(out / "report.html", tmp_path, 1)


def test_strings_from_the_files_are_escaped(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    evil = "<script>alert(1)</script>"
    (out / "summary.json").write_text(json.dumps(
        {"scenario": evil, "status": "ok", "message": evil, "design": {evil: evil},
         "parameters": {"x": evil}, "final_estimates": {evil: 1.0}}))
    t = np.linspace(0, 1, 11)
    np.savetxt(out / "trajectory.csv", np.column_stack([t, t, 0 * t, -t]), delimiter=",",
               header="t,y,yr,u", comments="")
    assert main(["report", str(out)]) == 0
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "<script" not in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    # not a scenario: the generic figure of trajectory.csv, and why
    assert "could not be drawn" in text and len(_pngs(text)) == 1


def test_a_directory_that_is_neither_is_refused(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "neither a sweep directory" in err and "Traceback" not in err
    assert not (tmp_path / "report.html").exists()
    assert main(["report", str(tmp_path / "missing")]) == 2


def test_two_swept_parameters_are_drawn_as_a_plane(tmp_path):
    # Example 1's Omega draws: the convergence times as colours over the (a, c) plane
    import matplotlib

    from adaptctl.report import figures, write_report

    out = tmp_path / "s"
    sweep("khalil-ex1-unknown", random={"a": "uniform(-1.9,1.9)", "c": "uniform(1.1,2.9)"},
          n=12, seed=2, overrides=FAST, out_dir=out, progress=False)
    text = write_report(out, worst=0).read_text(encoding="utf-8")
    assert "<h2>Over the plane of a and c</h2>" in text
    alts = [alt for _, alt in _pngs(text)]
    assert alts == ["histograms of the metrics", "metrics against a", "metrics against c",
                    "metrics over the plane of a and c"]
    # the figure: one panel per convergence metric and the ranking metric, each run's
    # colour its own value
    t = read_runs(out)
    col = {k: t.column(k).to_numpy() for k in ("a", "c", "theta_converge_time.c")}
    ok = np.ones(12, dtype=bool)
    fig = figures.plane("a", col["a"], "c", col["c"],
                        {"theta_converge_time.c": col["theta_converge_time.c"]}, ok)
    sc = [c for c in fig.axes[0].collections if isinstance(c, matplotlib.collections.PathCollection)][0]
    np.testing.assert_array_equal(sc.get_offsets(), np.column_stack([col["a"], col["c"]]))
    np.testing.assert_array_equal(sc.get_array(), col["theta_converge_time.c"])
    figures.pyplot().close(fig)
