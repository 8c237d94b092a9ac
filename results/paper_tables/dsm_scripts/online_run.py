"""The 3-flight online paper tables on the cached dense-core world (+ its degraded DSM), ref-odom as committed
(noise_model density), building matches dropped (drop) or lifted on the DSM (dsm, monkeypatched as the
proposed LocalizerConfig.building_lift: dsm).  usage: online_run.py drop|dsm OUT"""
import functools, shutil, sys
from pathlib import Path
cond, out = sys.argv[1], Path(sys.argv[2])
if cond == "dsm":
    from aeromap_fg.frontend import solvers
    from aeromap_fg.frontend.lifting import SurfaceLift, lift_matches
    from aeromap_fg.site import load_site
    import aeromap_fg.frontend.localizer as L
    _init = L.Localizer.__init__
    def init(self, site, *a, **k):  # the site each Localizer gets: its DSM lifts the building matches
        _init(self, site, *a, **k)
        solvers.lift_matches = functools.partial(lift_matches, surface=SurfaceLift(site))
    L.Localizer.__init__ = init
elif cond != "drop":
    raise SystemExit("drop|dsm")
out.mkdir(parents=True, exist_ok=True)
shutil.copy("/work/main/results/paper_tables/paper_tables.json", out / "paper_tables.json")  # the offline rows
from aeromap_fg.benchmarks.paper_tables import main
extra = sys.argv[3:]
sys.argv = ["paper_tables", "--online", "--world", "/tmp/h4/dsmworld", "--flights", "3", "--every", "3", "--latency", "1.0",
            "--matcher", "sift", "--workers", "1", "--out", str(out), "--work", str(out), *extra]
sys.exit(main(sys.argv[1:]))
