"""``single_frame flights`` with a whole front-end preset (its matcher_config included).

The bench builds its matcher from ``--matcher`` alone, so a preset's ``matcher_config``
(the ``fast`` preset's ONNX runtime, keypoint budgets, early stopping) would not reach it.
This runs the bench unchanged with the preset's matcher options merged into the one
``make_matcher`` call it makes, and every other preset key passed as ``--set``::

    python results/frontend_timing/fast_learned/run_preset.py fast --flight DIR/flights/lowalt_flight \
        --methods ours --prior-cov --every 2 [--set no_heading=true | --prior-sigma 50] --out F.json

Arguments after the preset are the bench's (``python -m aeromap_fg.benchmarks.single_frame
flights --help``); a ``--set`` given there wins over the preset's.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import yaml

import aeromap_fg.frontend.matchers as matchers
from aeromap_fg.benchmarks import single_frame
from aeromap_fg.config import load_yaml, resolve_preset


def main(argv: list[str]) -> int:
    preset, rest = argv[0], argv[1:]
    data = dict(load_yaml(resolve_preset(preset, "frontend")))
    matcher = data.pop("matcher")
    options = dict(data.pop("matcher_config", None) or {})
    make = matchers.make_matcher
    matchers.make_matcher = lambda name, **kw: make(name, **{**options, **kw})
    sets = [f"--set={k}={yaml.safe_dump(v, default_flow_style=True).strip().removesuffix('...').strip()}" for k, v in data.items()]
    rc = single_frame.main(["flights", "--matcher", matcher, *sets, *rest])
    if "--out" in rest:  # the record names the preset and the matcher options the bench line cannot show
        out = Path(rest[rest.index("--out") + 1])
        record = json.loads(out.read_text())
        record.update(preset=preset, preset_matcher_config=options,
                      command_preset="python results/frontend_timing/fast_learned/run_preset.py " + " ".join(argv))
        out.write_text(json.dumps(record, indent=2))
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
