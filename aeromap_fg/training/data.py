"""Training / validation imagery for the adapter: real multi-date orthophotos + procedural worlds.

Real imagery (the NAIP years, or a user's own folders of co-registered GeoTIFFs of one
area at several dates) is split spatially: the eastern ``val_east_frac`` of each area is
held out for validation and never seen in training.  The training part is used in its
eight dihedral variants (rotations / mirrors of the whole layout: new, equally valid
worlds).  Procedural worlds use disjoint seeds for training and validation.
No torch here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.training.pairs import Orthophoto, Pair, PairSpec, load_naip_years, sample_pair
from aeromap_fg.training.procedural import procedural_world

#: Seeds of procedural validation worlds are offset far from the training ones.
VAL_WORLD_SEED_OFFSET = 10_000


@dataclass
class Sources:
    train: list[Orthophoto]
    weights: list[float]
    val_real: list[Orthophoto]
    val_procedural: list[Orthophoto]


def split_east(ortho: Orthophoto, val_east_frac: float) -> tuple[Orthophoto, Orthophoto]:
    """(west part for training, east part held out)."""
    w, _ = ortho.extent_m
    cut = w * (1 - val_east_frac)
    return ortho.crop(0, cut, f"{ortho.name}/train"), ortho.crop(cut, w, f"{ortho.name}/val")


def procedural_orthos(seeds: list[int], size: int = 1024, gsd_m: float = 4.0, n_appearances: int = 3) -> list[Orthophoto]:
    return [Orthophoto(f"procedural-{s}", procedural_world(s, size, n_appearances), [f"a{i}" for i in range(n_appearances)], gsd_m) for s in seeds]


def build_sources(imagery: list[str | Path], val_east_frac: float = 0.3, procedural_worlds: int = 6, procedural_weight: float = 0.35, seed: int = 0, dihedral: bool = True, procedural_size: int = 1024) -> Sources:
    """Load each imagery folder (>= 2 co-registered dates), split it, add procedural worlds."""
    train, weights, val_real = [], [], []
    real = []
    for folder in imagery:
        if not Path(folder).is_dir():
            raise InputError(f"imagery folder not found: {folder}")
        ortho = load_naip_years(folder)
        if len(ortho.appearances) < 2:
            raise InputError(f"{folder}: needs at least two dates of the same area (found {len(ortho.appearances)})")
        tr, va = split_east(ortho, val_east_frac)
        real.extend(tr.dihedral(k) for k in (range(8) if dihedral else [0]))
        val_real.append(va)
    proc = procedural_orthos([seed * 100 + i for i in range(procedural_worlds)], procedural_size) if procedural_worlds else []
    val_proc = procedural_orthos([VAL_WORLD_SEED_OFFSET + seed * 100], procedural_size) if procedural_worlds else []
    if not real and not proc:
        raise InputError("no training imagery: give imagery folders or procedural_worlds > 0")
    train = real + proc
    if real and proc:
        weights = [(1 - procedural_weight) / len(real)] * len(real) + [procedural_weight / len(proc)] * len(proc)
    else:
        weights = [1 / len(train)] * len(train)
    return Sources(train, weights, val_real, val_proc)


def fixed_pairs(orthos: list[Orthophoto], spec: PairSpec, n: int, seed: int, cross_only: bool = True) -> list[Pair]:
    """A deterministic evaluation set: ``n`` pairs spread over ``orthos``, map/UAV from different dates."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        o = orthos[i % len(orthos)]
        k = len(o.appearances)
        a = int(rng.integers(k))
        b = int(rng.choice([j for j in range(k) if j != a])) if (cross_only and k > 1) else a
        out.append(sample_pair(rng, o, spec, (a, b)))
    return out
