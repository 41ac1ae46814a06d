"""Views of a stored capability map: a Meshcat heat map of D_k / M_k / C_k with a cut plane
(thesis Figs. 3.23-3.25) saved as a static HTML replay, the solutions of one voxel drawn on
the robot (Fig. 3.28 drill-down, one solution per replay frame), and a PNG summary.

Heat map: the built voxels with B_k = 1 (Eq. 3.88) as a Meshcat point cloud, one point per
voxel centre of the voxel's size, coloured by the index on a viridis scale; the cut keeps
the half space ``coordinate[axis] <= cut`` [m] (Fig. 3.23b). The PNG shows, for each index,
the slice of voxels nearest the cut plane.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ura.systems.capmaps.db import MapRecord, Store
from ura.systems.capmaps.spec import CapmapInputError

__all__ = ["INDEX_LABELS", "draw_solutions", "heat_map_html", "summary_png"]

INDEX_LABELS = {"D": "reachability D_k [%] (Eq. 3.87)", "M": "manipulability M_k (Eq. 3.92)",
                "C": "collision-free fraction C_k (Eq. 3.94)"}
_AXES = {"x": 0, "y": 1, "z": 2}


def _colors(values: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(3,K) viridis RGB in [0,1] of ``values`` scaled to their finite range (lo, hi)."""
    from matplotlib import colormaps

    v = np.asarray(values, dtype=float)
    finite = v[np.isfinite(v)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    t = np.clip((v - lo) / (hi - lo if hi > lo else 1.0), 0.0, 1.0)
    t[~np.isfinite(t)] = 0.0
    return colormaps["viridis"](t)[:, :3].T.copy(), lo, hi


def _cut(rows: dict[str, np.ndarray], axis: str, cut: float | None) -> np.ndarray:
    keep = rows["B"].copy()
    if cut is not None:
        keep &= rows["center"][:, _AXES[axis]] <= cut + 1e-9
    return keep


def _values(rows: dict[str, np.ndarray], index: str) -> np.ndarray:
    if index not in INDEX_LABELS:
        raise CapmapInputError(f"index must be one of D, M, C, got {index!r}")
    vals = rows[index]
    if index != "D" and not np.isfinite(vals[rows["B"]]).any():
        raise CapmapInputError(f"this map has no {index}_k values (build it "
                               f"{'with --collision SCENE' if index == 'C' else 'again'})")
    return vals


def heat_map_html(store: Store, m: MapRecord, html: Path, index: str = "D",
                  axis: str = "z", cut: float | None = None, voxel_id: int | None = None,
                  meshcat: Any = None) -> dict[str, Any]:
    """Write the heat map of ``index`` (D, M or C) cut at ``axis`` <= ``cut`` [m] as a static
    Meshcat HTML replay; with ``voxel_id``, the voxel's solutions are drawn on the robot (one
    per frame of the replay). Returns {"voxels": shown, "range": (lo, hi), "solutions": S}."""
    from pydrake.geometry import Meshcat, Rgba
    from pydrake.perception import PointCloud

    from ura.systems.common.atomic_io import atomic_write_text

    if axis not in _AXES:
        raise CapmapInputError(f"cut axis must be x, y or z, got {axis!r}")
    rows = store.voxel_indices(m)
    vals = _values(rows, index)
    keep = _cut(rows, axis, cut)
    meshcat = meshcat or Meshcat()
    cloud = PointCloud(int(keep.sum()), fields=_cloud_fields())
    cloud.mutable_xyzs()[:] = rows["center"][keep].T
    rgb, lo, hi = _colors(vals[keep])
    cloud.mutable_rgbs()[:] = np.round(255 * rgb).astype(np.uint8)
    meshcat.SetObject(f"/capmap/{index}", cloud, point_size=0.9 * m.spec.voxel_size,
                      rgba=Rgba(1, 1, 1, 1))
    solutions = 0
    if voxel_id is not None:
        solutions = draw_solutions(store, m, int(voxel_id), meshcat)
    atomic_write_text(html, meshcat.StaticHtml())
    return {"voxels": int(keep.sum()), "range": (lo, hi), "solutions": solutions,
            "html": str(html)}


def _cloud_fields() -> Any:
    from pydrake.perception import BaseField, Fields

    return Fields(BaseField.kXYZs | BaseField.kRGBs)


def draw_solutions(store: Store, m: MapRecord, voxel_id: int, meshcat: Any,
                   fps: float = 2.0, max_solutions: int = 64) -> int:
    """Record the stored IK solutions of voxel ``voxel_id`` on the registry model (one per
    replay frame, ``fps`` frames/s; at most ``max_solutions``, evenly spread) and mark the
    voxel; returns the number of solutions drawn."""
    from pydrake.geometry import MeshcatVisualizer, Rgba, Sphere
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from ura import models
    from ura.models.display import use_display_meshes

    detail = store.voxel_detail(m, voxel_id)
    if detail is None:
        raise CapmapInputError(f"voxel {voxel_id} is not built in this map")
    model = m.spec.kinematics.model
    if model is None:
        raise CapmapInputError(f"robot {m.robot} has no registry model to draw")
    meshcat.SetObject("/capmap/voxel", Sphere(0.5 * m.spec.voxel_size), Rgba(1, 0.2, 0.2, 0.6))
    meshcat.SetTransform("/capmap/voxel", RigidTransform(detail["center"]))
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    (instance,) = models.add_model(plant, model).values()
    use_display_meshes(plant, scene_graph)  # decimated meshes: a smaller HTML
    plant.Finalize()
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)  # illustration role only
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_ctx = plant.GetMyMutableContextFromRoot(context)
    q = detail["q"]
    if len(q) > max_solutions:  # evenly spread over the voxel's (pose, branch) order
        q = q[np.linspace(0, len(q) - 1, max_solutions).round().astype(int)]
    n = plant.num_positions(instance)
    meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
    for k in range(len(q)):
        qk = plant.GetPositions(plant_ctx, instance).copy()
        qk[:min(n, q.shape[1])] = q[k, :n]
        plant.SetPositions(plant_ctx, instance, qk)
        context.SetTime(k / fps)
        diagram.ForcedPublish(context)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    return int(len(q))


def summary_png(store: Store, m: MapRecord, png: Path, axis: str = "z",
                cut: float | None = None) -> dict[str, Any]:
    """A PNG of the D_k, M_k (and C_k where stored) slices nearest the plane ``axis`` = ``cut``
    [m] (default: the base origin's plane), one panel per index. Returns {"panels": [...]}."""
    import matplotlib.pyplot as plt

    from ura.systems.common.atomic_io import atomic_write_bytes

    if axis not in _AXES:
        raise CapmapInputError(f"cut axis must be x, y or z, got {axis!r}")
    rows = store.voxel_indices(m)
    spec = m.spec
    ax_i = _AXES[axis]
    others = [i for i in range(3) if i != ax_i]
    r, h = spec.resolution, spec.half_extent
    level = int(np.clip(np.floor(((0.0 if cut is None else cut) + h) / spec.voxel_size), 0,
                        r - 1))
    panels = [k for k in ("D", "M", "C") if np.isfinite(rows[k]).any()]
    fig, axs = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 4.2), squeeze=False)
    idx = np.floor((rows["center"] + h) / spec.voxel_size).astype(int).clip(0, r - 1) \
        if rows["center"].size else np.zeros((0, 3), int)
    sel = idx[:, ax_i] == level if idx.size else np.zeros(0, bool)
    for a, key in zip(axs[0], panels, strict=True):
        img = np.full((r, r), np.nan)
        vals = rows[key][sel]
        img[idx[sel, others[1]], idx[sel, others[0]]] = vals
        im = a.imshow(img, origin="lower", extent=(-h, h, -h, h), cmap="viridis")
        fig.colorbar(im, ax=a, shrink=0.8)
        names = "xyz"
        a.set_xlabel(f"{names[others[0]]} [m]")
        a.set_ylabel(f"{names[others[1]]} [m]")
        a.set_title(INDEX_LABELS[key], fontsize=9)
    plane = -h + (level + 0.5) * spec.voxel_size
    fig.suptitle(f"{m.robot} capability map, r={r}, slice {axis} = {plane:.3f} m", fontsize=10)
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(png, buf.getvalue())
    return {"panels": panels, "plane": plane, "png": str(png)}
