import time, numpy as np, torch, os
import os
PAIRS = os.environ.get("PAIRS", "/tmp/fast_learned_pairs.npz")  # the image pairs capture.py writes (lowalt seed 0, tuning)
os.environ["AEROMAP_FG_CACHE"] = "/tmp/fast_learned_cache"
from aeromap_fg.frontend.matchers import make_matcher
d = np.load(PAIRS)
mt = make_matcher("xfeat-lighterglue", top_k=1024, tile_top_k=2048, depth_confidence=0.95)
mo = make_matcher("xfeat-lighterglue", top_k=1024, tile_top_k=2048, depth_confidence=0.95, runtime="onnx")
key = lambda k: [tuple(p) for p in np.round(k.numpy(), 3)]
T = {"t": [], "o": []}
with torch.inference_mode():
    for i in range(4):
        for k in (f"u{i}", f"t{i}"):
            ft = mt._features(d[k], 2048); fo = mo._features(d[k], 2048)
            a, b = set(key(ft["keypoints"])), set(key(fo["keypoints"]))
            idx = {p: j for j, p in enumerate(key(ft["keypoints"]))}
            common = [p for p in key(fo["keypoints"]) if p in idx]
            jo = [j for j, p in enumerate(key(fo["keypoints"])) if p in idx]
            dd = float((fo["descriptors"][jo] - ft["descriptors"][[idx[p] for p in common]]).abs().max())
            print(k, len(a), len(b), "sym diff", len(a ^ b), "desc maxdiff", f"{dd:.1e}")
        for name, m in (("t", mt), ("o", mo)):
            c = time.process_time(); m._features(d[f"t{i}"], 2048); T[name].append(1000 * (time.process_time() - c))
        r1, r2 = mt.match(d[f"u{i}"], d[f"t{i}"]), mo.match(d[f"u{i}"], d[f"t{i}"])
        s1 = {tuple(np.r_[u, t].round(2)) for u, t in zip(r1.kpts_uav, r1.kpts_tile)}; s2 = {tuple(np.r_[u, t].round(2)) for u, t in zip(r2.kpts_uav, r2.kpts_tile)}
        print("matches", len(s1), len(s2), "jaccard", round(len(s1 & s2) / len(s1 | s2), 3))
print("tile features cpu ms torch", [round(x) for x in T["t"]], "onnx", [round(x) for x in T["o"]])
