"""Registration benchmark (``python -m aeromap_fg.benchmarks.registration``, ``aeromap-fg bench registration``): each matcher x each rectification (adapter) -> pseudo success, per yaw and scale bin.

Two data sets:

* ``naip``: real NAIP imagery of one North Dakota quarter-quad in four years
  (``--data``, default ``../shared/data/naip_nd``).  A *view* is a tile of the view year (default 2020)
  rendered like a nadir UAV image: random centre, random heading (any yaw), ground
  side ``view_m`` x ``s`` with ``s`` ~ U(0.7, 1.4), at ``view_px``.  The *map* is the
  map year (default 2015) around the view centre plus a prior error.
* ``flights``: simulator flights (``aeromap-fg simulate``): the UAV frame against the
  site's orthophoto around a noisy prior; true scale/yaw from the reference pose.

Rectifications (``--adapters``): ``none`` (the north-up tile at the nominal footprint;
neither protocol has a heading prior, so adapters are given none), ``true`` (the true scale and yaw undone: the upper bound an
adapter can reach), any adapter name (``fourier-mellin``, ``learned``) estimating them
from the images (options as ``NAME:KEY=VALUE;KEY=VALUE``, YAML values without commas, e.g.
``fourier-mellin:zooms=[1.0]``), and a confidence-gated adapter spelled ``NAME@C`` (e.g.
``fourier-mellin@0.25``): when the adapter's confidence is below ``C`` (or its estimate
is not finite) the pair is rectified exactly as ``none`` -- the semantics of the
localizer's ``min_adapter_confidence`` (``adapter_estimate_usable``); ``NAME+flip`` (also
``NAME+flip@C``) adds the localizer's yaw check with its default offsets: when the
adapter's rectified tile verifies with fewer than ``LocalizerConfig.yaw_check_inliers``
homography inliers, the tile turned by 180 deg (an adapter's yaw ambiguity) is matched too
and the best kept; ``NAME+turns`` also tries 90 and 270 deg (street grids), in the order
90, 180, 270, stopping at the first that reaches the threshold.  The bench applies the check to
every matcher (the localizer skips it for rotation-invariant ones such as SIFT).  An adapter's
estimate of a pair is computed once and shared by its gated variants and all matchers;
a (pair, tile) matched once is not matched again, so ``NAME@C`` costs no extra matching.

Success (the paper's pseudo success rate): a MAGSAC homography UAV -> tile exists and
maps the UAV image centre within ``success_m`` (20 m) of its true ground position.
Each report keeps every pair's row (true scale / yaw, the adapter's scale / yaw /
confidence, whether the gate fell back, success, centre error, inliers) and breaks the
success rate down by |true yaw| (0-45, 45-90, 90-135, 135-180 deg) and by scale (NAIP:
true scale < 0.9, 0.9-1.1, > 1.1) or altitude (flights: AGL terciles).

Gate calibration protocol (``gate`` sub-command; no threshold is tuned on the pairs it
is reported on): run ``none`` and the adapter on the *calibration* map years 2009 and
2012 against the 2020 views; for each candidate threshold (0 and the midpoints between
the sorted observed confidences) the gated success of every pair is the adapter's row
when its confidence reaches the threshold, else the ``none`` row (exact: the gated run
performs the same computations); the chosen threshold maximises the success rate
averaged over matchers and years (ties: the lowest).  The same choice is also made per
matcher (mean over the years of that matcher only): a rotation- and scale-invariant
matcher (SIFT) and a learned one need different gates, and a localizer preset fixes its
matcher.  The calibration views use ``--seed 1``, the held-out ones ``--seed 0``: other
map years *and* other views.  The thresholds are then used, unchanged, on the *held-out*
map year 2015: the global one as a run of ``NAME@C``, the per-matcher ones added by
``gate --apply`` as ``NAME@per-matcher``, composed from the held-out report's own ``none``
and ``NAME`` rows (exactly what a gated run matches, see ``compose_gated_rows``); results and
their commands: ``results/registration/`` (``MANIFEST.md``)::

    python -m aeromap_fg.benchmarks.registration naip --seed 1 --map-year 2012 --adapters none,fourier-mellin --out results/registration/registration_naip_2012_2020_cal.json
    python -m aeromap_fg.benchmarks.registration naip --seed 1 --map-year 2009 --adapters none,fourier-mellin --out results/registration/registration_naip_2009_2020_cal.json
    python -m aeromap_fg.benchmarks.registration gate results/registration/registration_naip_2012_2020_cal.json results/registration/registration_naip_2009_2020_cal.json \\
        --out results/registration/registration_gate_fourier-mellin.json
    python -m aeromap_fg.benchmarks.registration naip --pairs 30 --adapters none,true,fourier-mellin,fourier-mellin@C,learned \\
        --out results/registration/registration_naip_2015_2020.json --md results/registration/registration_naip_2015_2020.md
    python -m aeromap_fg.benchmarks.registration gate CAL_2012.json CAL_2009.json --apply results/registration/registration_naip_2015_2020.json \\
        --md results/registration/registration_naip_2015_2020.md
    python -m aeromap_fg.benchmarks.registration flights --flight runs/tiny/flights/tiny_flight --out runs/registration_flights.json

Modules: ``modes`` (the rectification mini-language), ``pair`` (one pair), ``datasets`` (the
NAIP and flight pairs), ``bench`` (the loop), ``summary`` (rates and bins), ``gate``
(calibration), ``report`` (tables), ``cli``.
"""

from .cli import main

__all__ = ["main"]
