"""Soil versus plant: the paper's K-means height clusters (Step 4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.cluster.vq import kmeans


@dataclass(frozen=True)
class HeightClusters:
    """K-means clusters of point heights (metres), sorted by mean height.

    soil: the soil clusters (Table I's 2 and 3) and everything below them (a hole,
    mismatched points); surface: the soil clusters alone, to fit the soil to.
    """

    means_m: np.ndarray
    counts: np.ndarray
    soil: np.ndarray
    surface: np.ndarray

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


def soil_clusters(
    means: np.ndarray, counts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Soil: the most populous cluster and its neighbours that are as tightly spaced
    and comparably large; plant clusters spread wider and hold fewer points."""
    k = len(means)
    g = int(np.argmax(counts))
    gaps = np.diff(means)
    near = [gaps[i] for i in (g - 1, g) if 0 <= i < k - 1]
    ref = 2.5 * min(near) if near else np.inf
    surface = np.zeros(k, dtype=bool)
    surface[g] = True
    j = g + 1
    while j < k and gaps[j - 1] <= ref and counts[j] >= 0.3 * counts[j - 1]:
        surface[j] = True
        j += 1
    i = g - 1
    while i >= 0 and gaps[i] <= ref and counts[i] >= 0.02 * counts[g]:
        surface[i] = True
        i -= 1
    soil = surface.copy()
    soil[: int(np.flatnonzero(surface).min())] = (
        True  # below the soil: holes, mismatches
    )
    return soil, surface


def cluster_heights(
    z: np.ndarray, k: int, rng: np.random.Generator, sample: int = 50_000
) -> tuple[HeightClusters, np.ndarray]:
    """Cluster heights into k groups (the paper's K-means, Step 4) and name the soil.
    Returns the clusters and each point's cluster."""
    sub = z[rng.integers(0, len(z), sample)] if len(z) > sample else z
    init = np.quantile(sub, (np.arange(k) + 0.5) / k)
    centres, _ = kmeans(sub[:, None].astype(float), init[:, None], thresh=1e-6)
    means = np.sort(centres[:, 0])
    empty = np.zeros(len(means), bool)
    labels = HeightClusters(means, empty, empty, empty).assign(z)
    counts = np.bincount(labels, minlength=len(means))
    soil, surface = soil_clusters(means, counts)
    return HeightClusters(means, counts, soil, surface), labels
