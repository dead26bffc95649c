"""The seeded views of the reconstruction protocol: which dataset views are the K inputs, and which
are the PSNR targets (never among the inputs)."""
from __future__ import annotations

import numpy as np

from common.hashing import stable_seed


def view_order(object_id: str, n_views: int) -> np.ndarray:
    """The input views used for K = 1..n, seeded per object: K views are the first K."""
    return np.random.default_rng(stable_seed(object_id, "recon-views")).permutation(n_views)


def psnr_targets(object_id: str, order: np.ndarray, max_views: int, n_views: int, pixels: int, resolution: int):
    """Target views (never among the first ``max_views`` inputs of ``order``) and their pixels, seeded per object."""
    rng = np.random.default_rng(stable_seed(object_id, "psnr-targets"))
    pool = order[max_views:]
    targets = rng.permutation(pool)[:n_views]
    return [(int(t), rng.integers(0, resolution * resolution, size=pixels)) for t in targets]
