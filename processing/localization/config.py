"""Configuration of plant localization: the farmer's a-priori values and the method's knobs."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

UNITS_PER_M = {"m": 1.0, "cm": 100.0, "mm": 1000.0}


def thread_pool() -> ThreadPoolExecutor:
    """Threads for a stage's independent pieces (angles, plants): numpy lets go
    of the interpreter inside its loops, so they share the cores (four at most:
    the pieces are a few milliseconds each)."""
    return ThreadPoolExecutor(max_workers=min(4, os.cpu_count() or 1))


@dataclass(frozen=True)
class LocateConfig:
    """Everything the paper derives stays automatic; these are the inputs and switches.

    A-priori (from the planter, the plot file's properties):
      row_spacing_m, seed_spacing_m, stalk_diameter_m (upper end of the crop's range).
    """

    row_spacing_m: float = 0.762
    seed_spacing_m: float = 0.18
    stalk_diameter_m: float = 0.045
    # the rows' compass bearing as planted (the plot file's row_azimuth_deg): only
    # the self-check reads it, to warn of a map whose rows run another way
    row_azimuth_deg: float | None = None
    units: str = "auto"  # auto | m | cm | mm
    method: str = "voting"
    # is there soil in the cloud? auto: read it with soil, and as a cloud without
    # (a cropped or TLS cloud: heights over the stalks' lowest points) where no
    # plant stands above a soil
    soil: str = "auto"
    # --- the paper's values, used as given ---
    height_clusters: int = 9  # K of the K-means on heights
    row_tolerance_m: float = (
        0.05  # the paper's row check; 'adaptive' widens it from the data
    )
    cell_m: float = 0.005  # voting grid resolution (paper: ~0.56 cm)
    # --- where we go beyond the paper (switch off to reproduce it) ---
    local_ground: bool = True  # a soil surface, not one global plane
    occupancy_votes: bool = True  # a cylinder votes per height level it holds points at
    refine_positions: bool = (
        True  # sub-cell stem base from the fitted (leaning) stalk axis
    )
    adaptive_row_tolerance: bool = True
    validate_stems: bool = True  # a plant needs stem evidence near the soil
    row_prior: bool = (
        True  # each row's plants chosen with the planter's spacing as prior
    )
    refit_rows: bool = True  # the rows' angle and scale refitted on the sure stems
    # --- fitting ---
    fit_sample: int = (
        200_000  # points used for the ground plane and the Hough transform
    )
    ransac_iterations: int = 400
    seed: int = 0

    def with_(self, **changes) -> LocateConfig:
        return replace(self, **changes)

    def validate(self) -> None:
        """Raise ValueError naming the bad option."""
        for name in ("row_spacing_m", "seed_spacing_m", "stalk_diameter_m", "cell_m"):
            v = getattr(self, name)
            if not (v > 0 and v < 100):
                raise ValueError(
                    f"--{name.removesuffix('_m').replace('_', '-')} must be a positive length in metres, got {v}"
                )
        if self.seed_spacing_m >= self.row_spacing_m * 4:
            raise ValueError(
                "--seed-spacing is larger than four row spacings: check the units (metres)"
            )
        if self.stalk_diameter_m >= self.seed_spacing_m:
            raise ValueError("--stalk-diameter must be smaller than --seed-spacing")
        if self.units not in ("auto", *UNITS_PER_M):
            raise ValueError(f"--units must be auto, m, cm or mm, got {self.units!r}")
        if self.soil not in ("auto", "present", "absent"):
            raise ValueError(
                f"--soil must be auto, present or absent, got {self.soil!r}"
            )
        if self.height_clusters < 3:
            raise ValueError("height_clusters must be at least 3")


PRESETS: dict[str, LocateConfig] = {
    "maize": LocateConfig(),
    # The drone paper as published: global plane, raw point counts, cell centres, 5 cm.
    "paper": LocateConfig(
        local_ground=False,
        occupancy_votes=False,
        refine_positions=False,
        adaptive_row_tolerance=False,
        validate_stems=False,
        row_prior=False,
        refit_rows=False,
    ),
}
