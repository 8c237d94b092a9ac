import time, numpy as np, torch
import os
PAIRS = os.environ.get("PAIRS", "/tmp/fast_learned_pairs.npz")  # the image pairs capture.py writes (lowalt seed 0, tuning)
from aeromap_fg.frontend.matchers import make_matcher
d = np.load(PAIRS)
res = {}
ms = {(dc, wc): make_matcher("xfeat-lighterglue", runtime="onnx", top_k=1024, tile_top_k=2048, depth_confidence=dc, width_confidence=wc)
      for dc, wc in ((0.95, 0.95), (0.9, 0.95), (0.8, 0.95), (0.95, 0.9), (0.9, 0.9))}
for rep in range(2):
    for i in range(4):
        for key, m in ms.items():
            u, t = d[f"u{i}"], d[f"t{i}"]
            m.glue.net.conf.depth_confidence, m.glue.net.conf.width_confidence = key  # the class-level conf is shared
            m.match(u, t)
            c = time.process_time(); r = m.match(u, t); c = 1000 * (time.process_time() - c)
            res.setdefault(key, []).append((c, len(r)))
for k, v in res.items():
    print(k, "cpu ms", round(np.mean([x[0] for x in v])), "matches", [x[1] for x in v[:4]])
