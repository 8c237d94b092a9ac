"""Per flight: the 20-flight online run without the lost mode (../paper_tables_online.json) against the run
with it (paper_tables_online.json here), and the lost mode's work from the loop's measurements.

    python results/paper_tables/online20/wide/compare.py WORK > results/paper_tables/online20/wide/compare.md
    python results/paper_tables/online20/wide/compare.py WORK NEW.json OLD.json   # other runs ("before" = OLD)

WORK: the run's work directory (its runs_online/<flight>/ours-ekf/measurements.csv).  When NEW holds only some
of OLD's flights, the pooled lines are left out and the seconds above 50 m are summed over NEW's flights.
"""
import csv, json, sys
from pathlib import Path

here = Path(__file__).parent
work = Path(sys.argv[1])
new = json.loads(Path(sys.argv[2] if len(sys.argv) > 2 else here / "paper_tables_online.json").read_text())
old = json.loads(Path(sys.argv[3] if len(sys.argv) > 3 else here.parent / "paper_tables_online.json").read_text())
EKF, ISAM = "ours + EKF/causal", "ours + iSAM2/smoothed"


def cell(row: dict) -> str:
    return f"{row['success_pct']:.1f} / {row['mean_m']:.2f} / {row['lost_s']:.0f}"


print("| flight | EKF before | EKF with lost mode | iSAM2 smoothed before | with lost mode | frames searched wide | "
      "found wide (accepted) | wide CPU s (per searched frame, ms) |")
print("|---|---|---|---|---|---:|---:|---|")
totals = [0, 0, 0, 0.0]
for name in new["flights"]:
    rows = list(csv.DictReader((work / "runs_online" / name / "ours-ekf" / "measurements.csv").open()))
    searched = [r for r in rows if int(r["wide_candidates"] or 0) > 0]
    found = [r for r in rows if r["search"] == "wide"]
    stats = json.loads((work / "runs_online" / name / "ours-ekf" / "stats.json").read_text())
    accepted = {round(t, 3) for t in stats["updates"]["accepted"]}
    n_acc = sum(round(float(r["t_capture"]), 3) in accepted for r in found)
    cpu = sum(float(r["wide_cpu_ms"] or 0) for r in searched) / 1000.0
    totals = [totals[0] + len(searched), totals[1] + len(found), totals[2] + n_acc, totals[3] + cpu]
    per = f"{1000 * cpu / len(searched):.0f}" if searched else "-"
    o, n = old["per_flight"][name], new["per_flight"][name]
    print(f"| {name} | {cell(o[EKF])} | {cell(n[EKF])} | {cell(o[ISAM])} | {cell(n[ISAM])} | {len(searched)} | "
          f"{len(found)} ({n_acc}) | {cpu:.1f} ({per}) |")
print(f"| all | | | | | {totals[0]} | {totals[1]} ({totals[2]}) | {totals[3]:.1f} |")
print()
print("Cells (the tables' per-flight cells): % of poses within 50 m / mean 3D error (m) / seconds above 50 m.")
if set(new["flights"]) != set(old["flights"]):
    for label in (EKF, ISAM):
        print(f"\n{label}, seconds above 50 m over these {len(new['flights'])} flights: "
              f"{sum(old['per_flight'][f][label]['lost_s'] for f in new['flights']):.0f} -> "
              f"{sum(new['per_flight'][f][label]['lost_s'] for f in new['flights']):.0f}")
    sys.exit(0)
for label in (EKF, ISAM):
    a, b = old["trajectory"][label], new["trajectory"][label]
    print(f"\n{label}: {100 * a['success_rate']:.2f} % -> {100 * b['success_rate']:.2f} % within 50 m, mean over the "
          f"poses within 50 m (the tables' mean 3D) {a['ape_successful']['mean']:.2f} -> {b['ape_successful']['mean']:.2f} m, "
          f"over all poses {a['ape']['mean']:.2f} -> {b['ape']['mean']:.2f} m, lost {old['lost_s_total'][label]:.0f} -> {new['lost_s_total'][label]:.0f} s, "
          f"flights > 30 s above 50 m: {sum(old['per_flight'][f][label]['lost_s'] > 30 for f in old['flights'])} -> "
          f"{sum(new['per_flight'][f][label]['lost_s'] > 30 for f in new['flights'])}")
