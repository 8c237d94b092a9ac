"""The one visual grammar of every evaluation figure and table.

* **Colour = estimator family.** A fixed, colour-blind-safe palette (Okabe & Ito, 2008)
  gives each family one hue: odometry, visual odometry, EKF, fixed-lag, iSAM2,
  retrieval, other. Several estimators of one family (fixed-lag 1 s / 5 s / 20 s) get
  distinct shades of the family hue, so no two estimators share a colour.
* **Line style = output.** ``<estimator>/smoothed`` is drawn solid, ``<estimator>/causal``
  dashed, in the estimator's colour: a filter and its smoother read as a pair.
* **One assignment per run.** :func:`assign` maps the full set of method names of a run
  to :class:`MethodStyle` once; every figure, the HTML tables and the LaTeX table use it.
* **Sizes.** ``paper`` figures are 3.5 in wide (one column) with 8 pt text; ``slides``
  figures are 8 in wide with 14 pt text. Legends sit outside the axes. Every figure is
  written as PNG, PDF and SVG (:func:`save_figure`).
* **Method filters and presets** (:func:`select`): ``--methods`` takes names or shell
  patterns; the ``headline`` preset keeps the rows a paper's headline figure needs.

Nothing here imports matplotlib at module import time (the CLI's ``--help`` stays instant).
"""

from __future__ import annotations

import colorsys
import fnmatch
import re
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Sequence

from aeromap_fg.errors import InputError

# Okabe-Ito colours, one per family. Yellow (#F0E442) is left out: it vanishes on white.
FAMILY_COLORS = {
    "odometry": "#555555",   # grey-black: dead reckoning, the floor every method must beat
    "vo": "#D55E00",         # vermillion: visual odometry (ORB-VO)
    "ekf": "#E69F00",        # orange
    "fixed-lag": "#009E73",  # bluish green
    "isam2": "#0072B2",      # blue
    "retrieval": "#CC79A7",  # reddish purple
    "other": "#56B4E9",      # sky blue
}
# Families told apart by name, first match wins: "retrieval + EKF" is the retrieval
# baseline (its front end is what differs), "ours + fixed-lag" a fixed-lag smoother.
FAMILY_RULES = (
    ("retrieval", re.compile(r"retriev")),
    ("vo", re.compile(r"\borb\b|orb[-_ ]?vo|\bvo\b|visual")),
    ("odometry", re.compile(r"odom|dead[-_ ]?reckon")),
    ("isam2", re.compile(r"isam")),
    ("fixed-lag", re.compile(r"fixed[-_ ]?lag|\blag\b")),
    ("ekf", re.compile(r"ekf|kalman|filter")),
)
FAMILY_ORDER = ("odometry", "vo", "ekf", "fixed-lag", "isam2", "retrieval", "other")
# Extra hues for unknown estimators (Paul Tol's muted scheme, also colour-blind safe).
OTHER_COLORS = ("#56B4E9", "#882255", "#999933", "#44AA99", "#332288", "#AA4499", "#117733")

OUTPUTS = ("causal", "smoothed")
LINESTYLES = {"smoothed": "-", "causal": (0, (4.0, 2.0)), None: "-"}
LINESTYLE_NAMES = {"smoothed": "solid", "causal": "dashed", None: "solid"}

# Error above which a pose counts as lost (the paper's success threshold).
LOST_M = 50.0


@dataclass(frozen=True)
class MethodStyle:
    """How one method is drawn: its estimator's colour, its output's line style."""

    name: str
    estimator: str
    output: str | None  # "causal", "smoothed" or None (a plain trajectory)
    family: str
    color: str  # "#rrggbb"

    @property
    def linestyle(self):
        return LINESTYLES[self.output]

    @property
    def dashed(self) -> bool:
        return self.output == "causal"

    @property
    def marker(self) -> str:
        return "o" if self.output != "causal" else "s"


def split_method(name: str) -> tuple[str, str | None]:
    """``"isam2/smoothed"`` -> ``("isam2", "smoothed")``; ``"orb"`` -> ``("orb", None)``."""
    head, sep, tail = name.rpartition("/")
    if sep and tail in OUTPUTS:
        return head, tail
    return name, None


def family_of(estimator: str) -> str:
    """The estimator family of a method or estimator name (``other`` when unknown)."""
    low = estimator.lower()
    for family, rule in FAMILY_RULES:
        if rule.search(low):
            return family
    return "other"


def _shade(hex_color: str, k: int, n: int) -> str:
    """The k-th of n clearly different shades of a hue (k = 0 is the hue itself when n = 1)."""
    if n == 1:
        return hex_color
    r, g, b = (int(hex_color[i:i + 2], 16) / 255.0 for i in (1, 3, 5))
    h, l, s = colorsys.rgb_to_hls(r, g, b)
    # Lightness from dark to mid: shades stay distinct from each other and readable on
    # white (HLS lightness above ~0.45 on these saturated hues fades into the page).
    lk = 0.20 + (0.44 - 0.20) * k / (n - 1)
    r, g, b = colorsys.hls_to_rgb(h, lk, max(s, 0.6))
    return "#{:02x}{:02x}{:02x}".format(*(int(round(255 * c)) for c in (r, g, b)))


def _lag_key(estimator: str) -> tuple:
    """Sort fixed-lag estimators by their lag (``fixed-lag 1 s`` before ``5 s`` before ``20 s``)."""
    m = re.search(r"(\d+(?:\.\d+)?)\s*s\b", estimator)
    return (0, float(m.group(1)), estimator) if m else (1, 0.0, estimator)


def assign(names: Iterable[str]) -> dict[str, MethodStyle]:
    """Styles for every method of a run; deterministic in the set of names (not their order)."""
    names = list(dict.fromkeys(names))
    estimators = sorted({split_method(n)[0] for n in names}, key=_lag_key)
    by_family: dict[str, list[str]] = {}
    for est in estimators:
        by_family.setdefault(family_of(est), []).append(est)
    colors: dict[str, str] = {}
    for family, ests in by_family.items():
        if family == "other":
            for i, est in enumerate(ests):
                colors[est] = OTHER_COLORS[i % len(OTHER_COLORS)]
        else:
            for i, est in enumerate(ests):
                colors[est] = _shade(FAMILY_COLORS[family], i, len(ests))
    out = {}
    for n in names:
        est, output = split_method(n)
        out[n] = MethodStyle(name=n, estimator=est, output=output, family=family_of(est), color=colors[est])
    return out


def order(names: Iterable[str]) -> list[str]:
    """Methods in reading order: by family, then estimator (lag), causal before smoothed."""
    def key(n):
        est, output = split_method(n)
        return (FAMILY_ORDER.index(family_of(est)), _lag_key(est), OUTPUTS.index(output) if output else -1)
    return sorted(names, key=key)


# Presets are data: the methods (as rules on family and output) a figure keeps.
PRESETS = {
    "all": None,
    # The paper's headline figure: the baselines, the causal filter, and what hindsight buys
    # (smoothed outputs of the smoothers; iSAM2's causal output for the pairing).
    "headline": (
        ("odometry", None), ("vo", None), ("retrieval", None), ("other", None),  # None: any output
        ("ekf", None),
        ("fixed-lag", "smoothed"),
        ("isam2", "causal"), ("isam2", "smoothed"),
    ),
}


def _preset_keeps(rules, name: str) -> bool:
    est, output = split_method(name)
    fam = family_of(est)
    return any(fam == f and (o is None or o == output) for f, o in rules)


def select(names: Sequence[str], methods: str | Sequence[str] | None = None, preset: str | None = None,
           strict: bool = True) -> list[str]:
    """The methods a figure shows: a preset (``all``, ``headline``) and/or names or patterns.

    ``methods`` is a comma-separated string or a list of names or shell patterns
    (``"isam2/*,ekf/causal"``); each must match at least one method. Returns the
    surviving names in their given order; InputError when nothing is left.
    ``strict=False`` (one flight of a run, which may lack some methods): patterns need not
    match and the result may be empty.
    """
    names = list(names)
    keep = names
    if preset is not None:
        if preset not in PRESETS:
            raise InputError(f"unknown preset {preset!r} (choose from {', '.join(PRESETS)})")
        rules = PRESETS[preset]
        if rules is not None:
            keep = [n for n in keep if _preset_keeps(rules, n)]
    if methods:
        patterns = [p.strip() for p in (methods.split(",") if isinstance(methods, str) else methods) if p.strip()]
        for p in patterns if strict else ():
            if not any(fnmatch.fnmatchcase(n, p) for n in names):
                raise InputError(f"--methods: {p!r} matches no method (have: {', '.join(names)})")
        keep = [n for n in keep if any(fnmatch.fnmatchcase(n, p) for p in patterns)]
    if not keep and strict:
        raise InputError("no method left to draw after --methods / --preset")
    return keep


# --- figure sizes and matplotlib settings -------------------------------------------------

@dataclass(frozen=True)
class FigureStyle:
    """Sizes for one medium: figure width (in), font size (pt), line width (pt)."""

    name: str
    width_in: float
    font_pt: float
    line_pt: float
    dpi: int

    def size(self, aspect: float = 0.72) -> tuple[float, float]:
        """(width, height) in inches for a height/width ratio."""
        return (self.width_in, self.width_in * aspect)


STYLES = {
    "paper": FigureStyle("paper", width_in=3.5, font_pt=8.0, line_pt=1.1, dpi=300),
    "slides": FigureStyle("slides", width_in=8.0, font_pt=14.0, line_pt=2.2, dpi=150),
}
FORMATS = ("png", "pdf", "svg")


def figure_style(name: str | FigureStyle = "paper") -> FigureStyle:
    if isinstance(name, FigureStyle):
        return name
    if name not in STYLES:
        raise InputError(f"unknown figure style {name!r} (choose from {', '.join(STYLES)})")
    return STYLES[name]


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported on first use only)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


@contextmanager
def context(fs: FigureStyle) -> Iterator:
    """matplotlib settings of a figure style; yields pyplot."""
    plt = pyplot()
    rc = {
        "font.size": fs.font_pt, "axes.titlesize": fs.font_pt, "axes.labelsize": fs.font_pt,
        "xtick.labelsize": fs.font_pt * 0.9, "ytick.labelsize": fs.font_pt * 0.9,
        "legend.fontsize": fs.font_pt * 0.85, "lines.linewidth": fs.line_pt,
        "axes.linewidth": 0.6 * fs.line_pt, "grid.linewidth": 0.4 * fs.line_pt, "grid.alpha": 0.35,
        "axes.spines.top": False, "axes.spines.right": False,
        "legend.frameon": False, "pdf.fonttype": 42, "ps.fonttype": 42,  # editable text in PDF
        "svg.fonttype": "none", "savefig.pad_inches": 0.02, "figure.dpi": 100,
    }
    with plt.rc_context(rc):
        yield plt


def save_figure(fig, out_stem: str | Path, dpi: int = 300, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Save ``fig`` as ``<stem>.png`` plus vector ``.pdf`` and ``.svg``; close it; return the paths (PNG first)."""
    plt = pyplot()
    stem = Path(out_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        fig.savefig(path, dpi=dpi if fmt == "png" else None, bbox_inches="tight",
                    metadata={"Date": None} if fmt == "svg" else None)
        paths.append(path)
    plt.close(fig)
    return paths


def legend_below(fig, handles, labels, ncol: int = 2):
    """One legend for the figure, under the axes (outside the data; needs a constrained layout)."""
    if not handles:
        return None
    return fig.legend(handles, labels, loc="outside lower center", ncols=min(ncol, len(handles)),
                      handlelength=2.8, columnspacing=1.2)


def hex_to_rgb(color: str) -> tuple[float, float, float]:
    return tuple(int(color[i:i + 2], 16) / 255.0 for i in (1, 3, 5))
