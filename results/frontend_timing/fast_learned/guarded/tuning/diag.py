"""The screened hypotheses behind each frame of a single-frame bench run (the crop guard's tuning).

    python results/frontend_timing/fast_learned/guarded/tuning/diag.py OUT.json BENCH_ARGS...

Runs ``aeromap_fg.benchmarks.single_frame flights BENCH_ARGS --out OUT.json`` in this process
with the localizer's screening and registration observed (nothing changed), and writes
OUT.diag.json: per frame, each full registration's screening score, the scale and the turn of
the similarity the screening placed it with (None: unscreened), and its PnP inliers.
"""

import json
import math
import sys

import numpy as np

import aeromap_fg.benchmarks.single_frame as bench
from aeromap_fg.frontend.localizer import Localizer

frames: list[list[dict]] = []
scores: dict = {}
screen_score, register, localize = Localizer._screen_score, Localizer._register, Localizer.localize


def observed_screen(self, frame, tile, turn_deg):
    out = screen_score(self, frame, tile, turn_deg)
    if out[1] is not None:
        scores[id(out[1])] = out[0]
    return out


def observed_register(self, frame, tile, turn_deg=0.0, placed=None):
    a = register(self, frame, tile, turn_deg, placed)
    scale = None if placed is None else float(math.sqrt(abs(np.linalg.det(placed[:, :2]))))
    frames[-1].append(dict(turn=turn_deg, scale=scale, score=scores.get(id(placed)) if placed is not None else None,
                           inliers=a.n_inliers, status=a.status))
    return a


def observed_localize(self, *args, **kwargs):
    frames.append([])
    scores.clear()
    return localize(self, *args, **kwargs)


Localizer._screen_score, Localizer._register, Localizer.localize = observed_screen, observed_register, observed_localize
out = sys.argv[1]
bench.main(["flights", *sys.argv[2:], "--out", out])
json.dump(frames, open(out.replace(".json", ".diag.json"), "w"), indent=0)
