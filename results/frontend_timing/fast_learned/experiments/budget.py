import time, numpy as np, torch
import os
PAIRS = os.environ.get("PAIRS", "/tmp/fast_learned_pairs.npz")  # the image pairs capture.py writes (lowalt seed 0, tuning)
from aeromap_fg.frontend.matchers import make_matcher
d = np.load(PAIRS)
res = {}
ms = {(a, b): make_matcher("xfeat-lighterglue", runtime="onnx", top_k=a, tile_top_k=b, depth_confidence=0.95) for a, b in ((2048, 2048), (1024, 2048), (768, 2048), (1024, 3072), (1024, 1536), (512, 2048))}
for rep in range(2):
    for i in range(4):
        for key, m in ms.items():
            u, t = d[f"u{i}"], d[f"t{i}"]
            m.match(u, t)  # UAV cached as in the localizer's turns
            c = time.process_time(); r = m.match(u, t[::-1, ::-1].copy() if False else t); c = 1000 * (time.process_time() - c)
            res.setdefault(key, []).append((c, len(r)))
for k, v in res.items():
    print(k, "cpu ms per tile match (UAV cached)", round(np.mean([x[0] for x in v])), "matches", [x[1] for x in v[:4]])
