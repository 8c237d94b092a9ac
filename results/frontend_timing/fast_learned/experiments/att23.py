import time, numpy as np, onnx, onnxruntime as ort, torch
from onnx import helper, TensorProto
torch.set_num_threads(1)
g = helper.make_graph([helper.make_node("Attention", ["q", "k", "v"], ["y"])], "a",
    [helper.make_tensor_value_info(n, TensorProto.FLOAT, [1, 1, None, 96]) for n in "qkv"], [helper.make_tensor_value_info("y", TensorProto.FLOAT, None)])
mdl = helper.make_model(g, opset_imports=[helper.make_opsetid("", 23)]); mdl.ir_version = 10
o = ort.SessionOptions(); o.intra_op_num_threads = 1; o.inter_op_num_threads = 1
s = ort.InferenceSession(mdl.SerializeToString(), o, providers=["CPUExecutionProvider"])
q, k, v = (np.random.rand(1, 1, 2048, 96).astype(np.float32) for _ in range(3))
y = s.run(None, {"q": q, "k": k, "v": v})[0]
t = time.process_time(); [s.run(None, {"q": q, "k": k, "v": v}) for _ in range(5)]; a = (time.process_time() - t) / 5 * 1000
with torch.inference_mode():
    tq, tk, tv = map(torch.from_numpy, (q, k, v))
    yt = torch.nn.functional.scaled_dot_product_attention(tq, tk, tv)
    t = time.process_time(); [torch.nn.functional.scaled_dot_product_attention(tq, tk, tv) for _ in range(5)]; b = (time.process_time() - t) / 5 * 1000
    t = time.process_time(); [torch.softmax(tq @ tk.transpose(-1, -2) / 96**0.5, -1) @ tv for _ in range(5)]; c = (time.process_time() - t) / 5 * 1000
print(f"ort Attention-23 {a:.1f} ms, torch sdpa {b:.1f} ms, explicit {c:.1f} ms, diff {np.abs(y - yt.numpy()).max():.2e}")
