"""Issue 13, the ladders' bounds, tuning only (tune_r3/tune_r4 of the rural tuning world of seed 8): for each lost
frame's prior of tune_lost_frames.py (the same draws in every run), how many (height, heading) hypotheses the
unbounded ladders make, and at which rank (``WideSearchConfig.hypotheses``' order, the most likely under the prior
first) the hypothesis nearest the truth comes, for a ratio bound of 2.5 and 3.

    python results/paper_tables/online20/ladders/bounds/hypothesis_rank.py > hypothesis_rank.txt
"""
import json
from pathlib import Path

import numpy as np

from aeromap_fg.pipeline.online import WideSearchConfig

here = Path(__file__).parent
print("flight t prior/true | r_max: hypotheses, rank of the nearest to the truth, its height / the true one | found (bounds/ run, G_default)")
for f in ("tune_r3", "tune_r4"):
    rows = json.loads((here / f"lost_frames_{f}.json").read_text())["rows"]
    for r in rows:
        agl = r["agl"] + r["dz"]
        su, sy = max(abs(r["dz"]) / 2.5, 10.0), np.radians(17.0)  # what the drawn prior claims
        cells = []
        for r_max in (2.5, 3.0):
            H = WideSearchConfig(enabled=True, max_agl_ratio=r_max, max_hypotheses=10 ** 6).hypotheses(agl, su, sy, 5.0)
            d = [(np.log(a / r["agl"]) / np.log(1.15)) ** 2 + ((y - np.radians(-r["dyaw"])) / np.radians(7.0)) ** 2 for a, y in H]
            k = int(np.argmin(d))
            cells.append(f"{r_max}: {len(H)}, {k}, {H[k][0] / r['agl']:.2f}")
        e = r["G_default"]["err_m"]
        print(f"{f} {r['t']:5.0f} {agl / r['agl']:.2f} | " + " | ".join(cells) + f" | {e is not None and e < 10}")
