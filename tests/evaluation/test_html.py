"""report.html opens from the run directory in headless Chromium with every figure loaded.

Needs Debian's ``chromium`` (``apt-get install -y chromium``); skips with the reason when
it is absent. The page reports ``data-figures="loaded/total"`` on its body once loaded;
the test reads it from the DOM Chromium dumps, and takes a screenshot in which the
figures' colours must show.
"""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from aeromap_fg.evaluation import evaluate_detailed, write_report
from aeromap_fg.evaluation.html import write_html
from tests.evaluation.helpers import flight, perturbed

CHROMIUM = next((shutil.which(c) for c in ("chromium", "chromium-browser") if shutil.which(c)), None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
         "--virtual-time-budget=15000"]
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install -y chromium)")


def chromium(tmp_path, url: str, *extra: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"  # a fresh profile per call
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *extra, url], capture_output=True,
                          text=True, timeout=180)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    gt = flight(800, speed=10.0)
    ev = evaluate_detailed(gt, {"ekf/causal": perturbed(gt, 2.0, walk=True, seed=2),
                                "isam2/causal": perturbed(gt, 1.5, walk=True, seed=3),
                                "isam2/smoothed": perturbed(gt, 0.5, walk=True, seed=4)}, lengths=(100, 200, 500))
    out = tmp_path_factory.mktemp("run") / "evaluation"
    write_report(out, ev, lengths=(100, 200, 500), settings={"success_m": 50.0}, title="html test")
    return out


def test_page_is_self_contained(report_dir):
    page = (report_dir / "report.html").read_text()
    n_img = page.count("<img class='fig'")
    assert n_img >= 8 and page.count("src='data:image/png;base64,") == n_img
    assert "http://" not in page and "https://" not in page  # nothing fetched from a server
    assert "href=\"rpe_boxes.pdf\"" in page and "href=\"rpe_boxes.svg\"" in page
    assert "isam2/smoothed" in page and "border-top-style:dashed" in page  # swatches as in the figures


@needs_chromium
def test_report_opens_in_headless_chromium_with_figures_loaded(tmp_path, report_dir):
    url = (report_dir / "report.html").as_uri()
    dom = chromium(tmp_path, url, "--dump-dom")
    assert dom.returncode == 0, dom.stderr[-2000:]
    m = re.search(r'data-figures="(\d+)/(\d+)"', dom.stdout)
    assert m, dom.stdout[:2000]
    loaded, total = int(m.group(1)), int(m.group(2))
    assert total >= 8 and loaded == total
    shot = tmp_path / "shot.png"
    res = chromium(tmp_path, url, f"--screenshot={shot}", "--window-size=1280,2400")
    assert res.returncode == 0 and shot.is_file(), res.stderr[-2000:]
    import matplotlib.image as mpimg

    img = (mpimg.imread(shot)[..., :3] * 255).astype(int)
    assert img.shape[0] >= 2000 and img.std() > 10
    # the iSAM2 blue (#0072B2) and the EKF orange (#E69F00) of the figures are on screen
    for rgb in ((0x00, 0x72, 0xB2), (0xE6, 0x9F, 0x00)):
        near = np.all(np.abs(img - np.array(rgb)) < 24, axis=-1)
        assert near.sum() > 200, rgb


@needs_chromium
def test_a_broken_figure_is_reported(tmp_path):
    """The status the test relies on can say no: a PNG that does not decode counts as not loaded."""
    good = tmp_path / "good.png"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    fig.savefig(good)
    plt.close(fig)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png at all")
    page = write_html(tmp_path / "report.html", title="t", figures=[("good", good), ("bad", bad)], tables=[], styles={})
    dom = chromium(tmp_path, page.as_uri(), "--dump-dom")
    assert 'data-figures="1/2"' in dom.stdout
