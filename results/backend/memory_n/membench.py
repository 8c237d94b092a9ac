"""Fresh memory against reused memory on this machine: system time of allocating, touching and freeing 64 MB ten times, and of growing the process by 8 x 64 MB (python membench.py)."""
import resource, time, numpy as np, sys
def ru():
    r = resource.getrusage(resource.RUSAGE_SELF); return r.ru_utime, r.ru_stime, r.ru_minflt
def bench(label, fn, reps=10):
    a = ru(); t = time.perf_counter()
    for _ in range(reps): fn()
    b = ru(); w = time.perf_counter() - t
    print(f"{label:40s} user {b[0]-a[0]:.3f} sys {b[1]-a[1]:.3f} minflt {b[2]-a[2]} wall {w:.3f}")
n = 64 * 2**20 // 8
def fresh():
    x = np.empty(n); x.fill(1.0); del x
bench("64MB alloc/touch/free x10", fresh)
keep = []
def grow():
    x = np.empty(n); x.fill(1.0); keep.append(x)
bench("grow by 64MB x8 (kept)", grow, 8)
keep.clear()
bench("64MB alloc/touch/free x10 after", fresh)
time.sleep(5)
bench("64MB alloc/touch/free x10 after 5s", fresh)
