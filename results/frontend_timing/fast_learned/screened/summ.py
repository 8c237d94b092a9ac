"""Summarise bench JSONs: python summ.py FILE..."""
import json, sys, collections
for f in sys.argv[1:]:
    d = json.load(open(f)); r = d["results"]["ours"]
    pf = r["per_frame"]
    hyp = [p.get("yaw_hypotheses") for p in pf if p.get("yaw_hypotheses") is not None]
    tiles = [p.get("search_tiles") for p in pf if p.get("search_tiles") is not None]
    print(f"{f.split('/')[-2]}/{f.split('/')[-1]:22s} n={r['frames']:3d} 5m={100*r['success_rate_at_m']['5']:5.1f}% 10m={100*r['success_rate_at_m']['10']:5.1f}% "
          f"cpu={r['cpu_ms_per_frame']:6.0f} wall={r['ms_per_frame']:6.0f} hyp={sum(hyp)/max(1,len(hyp)):.2f} tiles={sum(tiles)/max(1,len(tiles)):.1f} load={d.get('load_average')} "
          f"{ {k: v for k, v in r['statuses'].items() if k != 'ok'} }")
