"""Per-sample random state: one seed per (run seed, sample id, copy), independent of workers.

albumentations 2.0.8 measured: ``Compose.set_random_seed(s)`` (and ``Compose(seed=s)``) seeds
*every* child transform with the same ``s``, so within one call all children draw identical
streams — re-seeding per sample that way applied all of Affine/GaussianBlur/Sharpen (p=0.5
each) or none of them in 200 of 200 calls. We therefore hand the pipeline one shared pair of
generators through albumentations' own ``Compose.set_random_state``.
"""

from __future__ import annotations

import hashlib
import random

import numpy as np


def sample_seed(seed: int, sample_id: str, copy: int) -> int:
    """A 64-bit seed from (seed, sample id, copy k); stable across processes and platforms
    (no Python ``hash``, which is salted per process)."""
    digest = hashlib.blake2b(str(sample_id).encode("utf-8"), digest_size=16).digest()
    words = np.frombuffer(digest, dtype="<u4").tolist()
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFFFFFFFFFF, *words, int(copy)])
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def random_state(seed: int) -> tuple[np.random.Generator, random.Random]:
    """The (numpy, python) generator pair albumentations transforms draw from."""
    return np.random.default_rng(seed), random.Random(seed)
