import time, numpy as np, torch
import os
PAIRS = os.environ.get("PAIRS", "/tmp/fast_learned_pairs.npz")  # the image pairs capture.py writes (lowalt seed 0, tuning)
from aeromap_fg.frontend.matchers import make_matcher
from aeromap_fg.frontend.matchers._torch import image_to_tensor
d = np.load(PAIRS)
m = make_matcher("xfeat-lighterglue", runtime="onnx", top_k=2048, depth_confidence=0.95)
F = torch.nn.functional; xf = m.xfeat
def tm(f, n=3):
    f(); t = time.process_time()
    for _ in range(n): r = f()
    return 1000 * (time.process_time() - t) / n, r
for key in ("u0", "t0"):
    rgb = d[key]
    x = image_to_tensor(torch, rgb); H, W = x.shape[-2:]; H32, W32 = H//32*32, W//32*32
    x = F.interpolate(x, (H32, W32), mode="bilinear", align_corners=False)
    with torch.inference_mode():
        ms_bb, (M1, K1, H1) = tm(lambda: m.backbone(x))
        ms_norm, M1n = tm(lambda: F.normalize(M1, dim=1))
        ms_hm, K1h = tm(lambda: xf.get_kpts_heatmap(K1))
        ms_nms, mk = tm(lambda: xf.NMS(K1h, threshold=0.05, kernel_size=5))
        def sc():
            s = (xf.interpolator.__class__("nearest")(K1h, mk, H32, W32) * xf.interpolator.__class__("bilinear")(H1, mk, H32, W32)).squeeze(-1)
            return s
        ms_sc, s = tm(sc)
        ms_sort, idx = tm(lambda: torch.argsort(-s)[:, :2048])
        mk2 = torch.stack([torch.gather(mk[..., 0], -1, idx), torch.gather(mk[..., 1], -1, idx)], dim=-1)
        ms_samp, f = tm(lambda: F.normalize(xf.interpolator(M1n, mk2, H=H32, W=W32), dim=-1))
        ms_all, _ = tm(lambda: m._features(rgb))
    print(key, rgb.shape, f"kpts {mk.shape[1]} bb {ms_bb:.0f} norm {ms_norm:.0f} heatmap {ms_hm:.0f} nms {ms_nms:.0f} scores {ms_sc:.0f} sort {ms_sort:.1f} sample {ms_samp:.0f} all {ms_all:.0f}")
with torch.inference_mode():
    f0 = m._features(d["u0"]); f1 = m._features(d["t0"])
    data = {"keypoints0": f0["keypoints"][None], "keypoints1": f1["keypoints"][None], "descriptors0": f0["descriptors"][None], "descriptors1": f1["descriptors"][None],
            "image_size0": torch.tensor(f0["image_size"], dtype=torch.float32)[None], "image_size1": torch.tensor(f1["image_size"], dtype=torch.float32)[None]}
    for dc in (0.95, -1):
        m.glue.net.conf.depth_confidence = dc
        ms, out = tm(lambda: m.glue(data, min_conf=0.1))
        print("glue depth_conf", dc, f"{ms:.0f} ms", "stop", out["stop"], "matches", len(out["matches"][0]), f0["keypoints"].shape, f1["keypoints"].shape)
    m.glue.net.conf.width_confidence = -1
    ms, out = tm(lambda: m.glue(data, min_conf=0.1)); print("glue no prune no stop", f"{ms:.0f}", len(out["matches"][0]))
