import time, glob, numpy as np, torch, onnxruntime as ort
import os
PAIRS = os.environ.get("PAIRS", "/tmp/fast_learned_pairs.npz")  # the image pairs capture.py writes (lowalt seed 0, tuning)
from aeromap_fg.frontend.matchers import make_matcher
from aeromap_fg.frontend.matchers.onnx_export import ort_session
from aeromap_fg.frontend.matchers._torch import image_to_tensor
torch.set_num_threads(1)
d = np.load(PAIRS)
v1 = ort_session(glob.glob("/root/.cache/aeromap_fg/onnx/xfeat_backbone-*-v1.onnx")[0])
v2 = ort_session(glob.glob("/tmp/fast_learned_cache/onnx/xfeat_detector-*-v2.onnx")[0])
m = make_matcher("xfeat-lighterglue", top_k=2048)
xf = m.xfeat
F = torch.nn.functional
res = {"v1": [], "v2": []}
with torch.inference_mode():
    for rep in range(4):
        for i in range(4):
            x = image_to_tensor(torch, d[f"t{i}"]); H, W = x.shape[-2:]
            x = F.interpolate(x, (H // 32 * 32, W // 32 * 32), mode="bilinear", align_corners=False).mean(1, keepdim=True).numpy()
            c = time.process_time()
            M1, K1, H1 = (torch.from_numpy(o) for o in v1.run(None, {"image": x}))
            M1 = F.normalize(M1, dim=1); K1h = xf.get_kpts_heatmap(K1); p1 = xf.NMS(K1h, 0.05, 5)
            res["v1"].append(1000 * (time.process_time() - c))
            c = time.process_time()
            feats, hm, rel, keep = v2.run(None, {"image": x, "threshold": np.array(0.05, np.float32)})
            r, cc = np.nonzero(keep[0, 0]); p2 = np.stack([cc, r], -1)
            res["v2"].append(1000 * (time.process_time() - c))
            assert (p2 == p1[0].numpy()).all()
print({k: (round(np.mean(v)), round(np.median(v))) for k, v in res.items()})
