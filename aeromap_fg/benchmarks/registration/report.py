"""Markdown tables of a registration report: success per matcher x rectification and bin, the
adapters' own accuracy, the swap test, the pairs won and lost; the page writer."""

from __future__ import annotations

from pathlib import Path

from aeromap_fg.io.files import write_text

from .summary import gains_and_losses


def pct(x) -> str:
    """A rate as a whole percentage; ``-`` for None."""
    return "-" if x is None else f"{100 * x:.0f}"


def format_tables(report: dict) -> str:
    """Markdown: success overall and per bin for every matcher x rectification, then the adapters' own accuracy."""
    res = report["results"]
    if not res:
        return "(no results)\n"
    first = next(iter(res.values()))
    bin_names = [k for k in first if k.startswith("by_")]
    heads = []
    for b in bin_names:
        what = {"by_yaw": "|yaw| {} deg", "by_scale": "scale {}", "by_agl": "AGL {}"}.get(b, b[3:] + " {}")
        heads += [f"{what.format(label)} (n={v['n']})" for label, v in first[b].items()]
    lines = [f"Success (%) within {report['success_m']:g} m, overall and per bin (n pairs per bin in the header).", "",
             "| matcher | rectification | overall (n=%d) | " % first["n"] + " | ".join(heads) + " | median error of successes (m) | ms/frame |",
             "|---|---|" + "---:|" * (1 + len(heads) + 2)]
    for key, r in res.items():
        matcher, mode = key.split("|")
        cells = [pct(v["success_rate"]) for b in bin_names for v in r[b].values()]
        med = "-" if r["median_centre_error_m_success"] is None else f"{r['median_centre_error_m_success']:.1f}"
        lines.append(f"| {matcher} | {mode} | **{pct(r['success_rate'])}** | " + " | ".join(cells) + f" | {med} | {r['ms_per_frame']:.0f} |")
    acc_rows = {}
    for key, r in res.items():
        mode = key.split("|")[1]
        if "adapter" in r and mode not in acc_rows:
            acc_rows[mode] = r["adapter"]
    if acc_rows:
        lines += ["", "Adapter estimates themselves (ungated; the same for every matcher):", "",
                  "| rectification | yaw within 10 deg (%) | yaw off by ~180 deg (%) | scale within 10% (%) | median abs log-scale error | median yaw error (deg) | median confidence | fallback (%) |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for mode, a in acc_rows.items():
            lines.append(f"| {mode} | {pct(a['yaw_within_10deg'])} | {pct(a['yaw_flipped_180'])} | {pct(a['scale_within_10pct'])} | "
                         f"{a['median_abs_log_scale']:.3f} | {a['median_yaw_error_deg']:.1f} | {a['median_confidence']:.3f} | {pct(a['fallback_rate'])} |")
    att = [(k, r["attribution"]) for k, r in res.items() if "attribution" in r]
    if att:
        lines += ["", "Swap test on the lost pairs: re-matched with the adapter's scale and the true yaw, and with the true scale and its yaw:", "",
                  "| matcher | rectification | lost | won back with the true yaw | won back with the true scale |", "|---|---|---:|---:|---:|"]
        for k, a in att:
            m, mode = k.split("|")
            lines.append(f"| {m} | {mode} | {a['lost']} | {a['won_with_true_yaw']} | {a['won_with_true_scale']} |")
    return "\n".join(lines) + "\n" + format_gains_and_losses(res)



def format_gains_and_losses(res: dict) -> str:
    """The won / lost table of ``gains_and_losses`` (empty without an adapter next to ``none``)."""
    g = gains_and_losses(res)
    if not g:
        return ""
    lines = ["", "Pairs an adapter wins / loses against `none` (same pairs, same matcher), and what its estimate got wrong on the lost ones:", "",
             "| matcher | rectification | won | lost | lost: scale off > 10% | lost: scale < 0.75 x true | lost: yaw off > 10 deg | lost: yaw off ~180 deg | lost: scale and yaw right | lost: median confidence |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for x in g:
        mc = "-" if x["lost_median_confidence"] is None else f"{x['lost_median_confidence']:.3f}"
        lines.append(f"| {x['matcher']} | {x['rectification']} | {x['gained']} | {x['lost']} | {x['lost_scale_off_10pct']} | {x['lost_scale_under_0.75']} | "
                     f"{x['lost_yaw_off_10deg']} | {x['lost_yaw_flipped_180']} | {x['lost_both_right']} | {mc} |")
    return "\n".join(lines) + "\n"


def format_header(report: dict) -> str:
    """One line naming the pairs of a report (data set, sizes, seed)."""
    if report["dataset"] == "naip":
        return (f"NAIP map {report['map_year']} vs view {report['view_year']}: {report['pairs']} pairs, view {report['view_m']:g} m at "
                f"{report['view_px']} px, scale U{tuple(report['scale_range'])}, any yaw, prior error N(0, {report['prior_sigma_m']:g} m) "
                f"per axis, seed {report['seed']}.")
    return f"Flights {', '.join(Path(f).name for f in report['flights'])}: {report['frames']} frames (every {report['every']}), seed {report['seed']}."


def print_table(report: dict) -> None:
    """Print the header and the tables."""
    print("\n" + format_header(report) + "\n\n" + format_tables(report))



def write_md(path: Path, report: dict, command: str) -> None:
    """The report's markdown page (header, command, tables)."""
    write_text(path, f"# Registration benchmark\n\n{format_header(report)}\n\n" + (f"Command: `{command}`\n\n" if command else "")
                    + format_tables(report))
    print(f"wrote {path}")
