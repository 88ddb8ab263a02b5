"""`survey merge`: several clouds of one plot into one (the ToF paper merges four
views): each cloud is registered to the first by a coarse alignment (FPFH features
matched with RANSAC, open3d) refined by point-to-plane ICP, and the fit is reported
as ICP's fitness (share of points with a partner) and inlier RMSE.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from processing.cloud import PointCloud
from processing.errors import ProcessingError


class MergeError(ProcessingError):
    pass


@dataclass(frozen=True)
class Registration:
    source: str
    transform: np.ndarray  # 4x4, source -> reference
    fitness: float
    rmse: float  # in the clouds' units


def _o3d(xyz: np.ndarray):
    import open3d as o3d

    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(np.asarray(xyz, float))
    return pc


def _prepare(pc, voxel: float):
    import open3d as o3d

    down = pc.voxel_down_sample(voxel)
    down.estimate_normals(
        o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30)
    )
    fpfh = o3d.pipelines.registration.compute_fpfh_feature(
        down, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100)
    )
    return down, fpfh


def register(
    source: np.ndarray, target: np.ndarray, voxel: float, seed: int = 0
) -> tuple[np.ndarray, float, float]:
    """(4x4 source->target, fitness, inlier RMSE): coarse by FPFH + RANSAC, then
    point-to-plane ICP on the full-resolution points near each other."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    o3d.utility.random.seed(seed)
    src, tgt = _o3d(source), _o3d(target)
    s_down, s_f = _prepare(src, voxel)
    t_down, t_f = _prepare(tgt, voxel)
    coarse = reg.registration_ransac_based_on_feature_matching(
        s_down,
        t_down,
        s_f,
        t_f,
        True,
        1.5 * voxel,
        reg.TransformationEstimationPointToPoint(False),
        3,
        [
            reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
            reg.CorrespondenceCheckerBasedOnDistance(1.5 * voxel),
        ],
        reg.RANSACConvergenceCriteria(200_000, 0.999),
    )
    fine_src = src.voxel_down_sample(voxel / 3)
    fine_tgt = tgt.voxel_down_sample(voxel / 3)
    for pc in (fine_src, fine_tgt):
        pc.estimate_normals(
            o3d.geometry.KDTreeSearchParamHybrid(radius=voxel, max_nn=30)
        )
    t = coarse.transformation
    for dist in (2 * voxel, voxel, voxel / 3):  # tighten as it converges
        icp = reg.registration_icp(
            fine_src,
            fine_tgt,
            dist,
            t,
            reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(max_iteration=60),
        )
        t = icp.transformation
    return np.asarray(t), float(icp.fitness), float(icp.inlier_rmse)


def merge(
    clouds: list[PointCloud], voxel: float, min_fitness: float = 0.2
) -> tuple[PointCloud, list[Registration]]:
    """All clouds in the first one's frame, and how each was registered. Each
    round registers every cloud still out against everything merged so far and
    takes the one that fits best, so a view opposite the first joins through the
    views beside it."""
    if len(clouds) < 2:
        raise MergeError("merge needs at least two clouds")
    ref = clouds[0]
    regs: dict[int, Registration] = {0: Registration(ref.source, np.eye(4), 1.0, 0.0)}
    placed = {0: ref.xyz}
    todo = list(range(1, len(clouds)))
    while todo:
        target = np.vstack(list(placed.values()))
        tries = {k: register(clouds[k].xyz, target, voxel) for k in todo}
        k = max(tries, key=lambda j: tries[j][1])
        t, fit, rmse = tries[k]
        if fit < min_fitness:
            raise MergeError(
                f"{clouds[k].source}: does not register to {ref.source} (ICP fitness "
                f"{fit:.2f}): not a view of the same plot, or too little overlap"
            )
        regs[k] = Registration(clouds[k].source, t, fit, rmse)
        placed[k] = clouds[k].xyz @ t[:3, :3].T + t[:3, 3]
        todo.remove(k)
    order = sorted(placed)
    rgb = [clouds[k].rgb for k in order]
    colours = np.vstack(rgb) if all(r is not None for r in rgb) else None
    merged = PointCloud(
        np.vstack([placed[k] for k in order]), colours, ref.georef, "merged"
    )
    return merged, [regs[k] for k in order]
