"""Soil versus plant: the paper's K-means height clusters (Step 4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.cluster.vq import kmeans


@dataclass(frozen=True)
class HeightClusters:
    """K-means clusters of point heights (metres), sorted by mean height."""

    means_m: np.ndarray
    counts: np.ndarray
    soil: np.ndarray  # bool per cluster: soil (or below it)

    def assign(self, z: np.ndarray) -> np.ndarray:
        mids = (self.means_m[1:] + self.means_m[:-1]) / 2
        return np.searchsorted(mids, z)

    @property
    def soil_top_m(self) -> float:
        """Upper edge of the highest soil cluster (midway to the next one)."""
        top = int(np.flatnonzero(self.soil).max())
        if top + 1 >= len(self.means_m):
            return float(self.means_m[top])
        return float((self.means_m[top] + self.means_m[top + 1]) / 2)


def cluster_heights(
    z: np.ndarray, k: int, rng: np.random.Generator, sample: int = 100_000
) -> HeightClusters:
    """Cluster heights into k groups; the soil clusters are the most populous one,
    those below it, and those just above it of comparable size (Table I's 2 and 3)."""
    sub = (
        z[rng.choice(len(z), min(len(z), sample), replace=False)]
        if len(z) > sample
        else z
    )
    init = np.quantile(sub, (np.arange(k) + 0.5) / k)
    centres, _ = kmeans(sub[:, None].astype(float), init[:, None], thresh=1e-6)
    means = np.sort(centres[:, 0])
    hc = HeightClusters(means, np.zeros(len(means), int), np.zeros(len(means), bool))
    counts = np.bincount(hc.assign(z), minlength=len(means))
    g = int(np.argmax(counts))
    soil = np.arange(len(means)) <= g
    j = g + 1
    while (
        j < len(means)
        and counts[j] >= 0.3 * counts[j - 1]
        and counts[j] >= 0.1 * counts[g]
    ):
        soil[j] = True
        j += 1
    return HeightClusters(means, counts, soil)
