import time, numpy as np, torch, warnings, onnxruntime as ort
import os
PAIRS = os.environ.get("PAIRS", "/tmp/fast_learned_pairs.npz")  # the image pairs capture.py writes (lowalt seed 0, tuning)
from aeromap_fg.frontend.matchers import make_matcher
torch.set_num_threads(1)
d = np.load(PAIRS)
m = make_matcher("xfeat-lighterglue", runtime="onnx", top_k=2048, depth_confidence=0.95)
net = m.glue.net.eval()
from kornia.feature.lightglue import normalize_keypoints
F = torch.nn.functional

def rot(x, c, s):
    B, H, N, D = x.shape
    xr = x.reshape(B, H, N, D // 2, 2)
    x2 = torch.stack((-xr[..., 1], xr[..., 0]), -1).reshape(B, H, N, D)
    return x * c + x2 * s

def attn(q, k, v):
    w = torch.softmax((q @ k.transpose(-1, -2)) * (q.shape[-1] ** -0.5), -1)
    return w @ v

def self_block(b, x, c, s):
    B, N, D = x.shape; H = b.num_heads
    qkv = b.Wqkv(x).reshape(B, N, H, D // H, 3).transpose(1, 2)
    q, k, v = qkv[..., 0], qkv[..., 1], qkv[..., 2]
    ctx = attn(rot(q, c, s), rot(k, c, s), v)
    msg = b.out_proj(ctx.transpose(1, 2).reshape(B, N, D))
    return x + b.ffn(torch.cat([x, msg], -1))

def cross_block(b, x0, x1):
    B, M, D = x0.shape; N = x1.shape[1]; H = b.heads
    sp = lambda t: t.reshape(B, t.shape[1], H, D // H).transpose(1, 2)
    qk0, qk1, v0, v1 = sp(b.to_qk(x0)), sp(b.to_qk(x1)), sp(b.to_v(x0)), sp(b.to_v(x1))
    # one similarity matrix serves both directions, as LightGlue's own bidirectional attention
    sim = (qk0 @ qk1.transpose(-1, -2)) * ((D // H) ** -0.5)
    m0 = torch.softmax(sim, -1) @ v1
    m1 = torch.softmax(sim.transpose(-1, -2), -1) @ v0
    m0 = b.to_out(m0.transpose(1, 2).reshape(B, M, D)); m1 = b.to_out(m1.transpose(1, 2).reshape(B, N, D))
    return x0 + b.ffn(torch.cat([x0, m0], -1)), x1 + b.ffn(torch.cat([x1, m1], -1))

def enc(k):
    p = net.posenc.Wr(k)  # B N F/2
    B, N, h = p.shape
    c = torch.stack([torch.cos(p)] * 2, -1).reshape(B, 1, N, 2 * h)
    s = torch.stack([torch.sin(p)] * 2, -1).reshape(B, 1, N, 2 * h)
    return c, s

class Full(torch.nn.Module):
    def __init__(self, net): super().__init__(); self.net = net
    def forward(self, k0, k1, d0, d1):
        d0 = self.net.input_proj(d0); d1 = self.net.input_proj(d1)
        c0, s0 = enc(k0); c1, s1 = enc(k1)
        for i in range(self.net.conf.n_layers):
            t = self.net.transformers[i]
            d0 = self_block(t.self_attn, d0, c0, s0); d1 = self_block(t.self_attn, d1, c1, s1)
            d0, d1 = cross_block(t.cross_attn, d0, d1)
        la = self.net.log_assignment[-1]
        md0, md1 = la.final_proj(d0), la.final_proj(d1)
        dd = md0.shape[-1]
        sim = (md0 / dd**0.25) @ (md1 / dd**0.25).transpose(1, 2)
        z0, z1 = la.matchability(d0), la.matchability(d1)
        return F.log_softmax(sim, 2) + F.log_softmax(sim, 1) + F.logsigmoid(z0) + F.logsigmoid(z1).transpose(1, 2)

with torch.inference_mode():
    f0 = m._features(d["u0"]); f1 = m._features(d["t0"])
    k0 = normalize_keypoints(f0["keypoints"][None], torch.tensor(f0["image_size"], dtype=torch.float32)[None])
    k1 = normalize_keypoints(f1["keypoints"][None], torch.tensor(f1["image_size"], dtype=torch.float32)[None])
    D0, D1 = f0["descriptors"][None], f1["descriptors"][None]
full = Full(net).eval()
with warnings.catch_warnings(), torch.no_grad():
    warnings.simplefilter("ignore")
    torch.onnx.export(full, (k0, k1, D0, D1), "/tmp/fast_learned_lighterglue_fixed_depth.onnx", input_names=["k0", "k1", "d0", "d1"], output_names=["scores"],
        dynamic_axes={"k0": {1: "m"}, "k1": {1: "n"}, "d0": {1: "m"}, "d1": {1: "n"}, "scores": {1: "m", 2: "n"}}, opset_version=17, dynamo=False)
o = ort.SessionOptions(); o.intra_op_num_threads = 1; o.inter_op_num_threads = 1; o.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
s = ort.InferenceSession("/tmp/fast_learned_lighterglue_fixed_depth.onnx", o, providers=["CPUExecutionProvider"])
inp = {"k0": k0.numpy(), "k1": k1.numpy(), "d0": D0.numpy(), "d1": D1.numpy()}
s.run(None, inp)
t = time.process_time(); 
for _ in range(3): so = s.run(None, inp)[0]
print("ort full fixed depth", 1000*(time.process_time()-t)/3)
with torch.inference_mode():
    full(k0, k1, D0, D1)
    t = time.process_time()
    for _ in range(3): st = full(k0, k1, D0, D1)
    print("torch rewritten fixed depth", 1000*(time.process_time()-t)/3, "maxdiff", np.abs(st.numpy()-so).max())
    net.conf.depth_confidence = -1; net.conf.width_confidence = -1
    ref = net({"image0": {"keypoints": f0["keypoints"][None], "descriptors": D0, "image_size": torch.tensor(f0["image_size"], dtype=torch.float32)[None]},
               "image1": {"keypoints": f1["keypoints"][None], "descriptors": D1, "image_size": torch.tensor(f1["image_size"], dtype=torch.float32)[None]}})
    la = ref["log_assignment"][0, :-1, :-1].numpy()
    print("vs kornia fixed depth: maxdiff", np.abs(la - so[0]).max())
def kor(dc, wc):
    net.conf.depth_confidence = dc; net.conf.width_confidence = wc
    return net({"image0": {"keypoints": f0["keypoints"][None], "descriptors": D0, "image_size": torch.tensor(f0["image_size"], dtype=torch.float32)[None]},
               "image1": {"keypoints": f1["keypoints"][None], "descriptors": D1, "image_size": torch.tensor(f1["image_size"], dtype=torch.float32)[None]}})
res = {}
with torch.inference_mode():
    for rep in range(3):
        for name, fn in (("ort_full", lambda: s.run(None, inp)), ("kornia_fixed", lambda: kor(-1, -1)), ("kornia_prune_stop", lambda: kor(0.95, 0.95)), ("torch_rewritten", lambda: full(k0, k1, D0, D1))):
            t = time.process_time(); fn(); res.setdefault(name, []).append(1000 * (time.process_time() - t))
print({k: [round(x) for x in v] for k, v in res.items()})
