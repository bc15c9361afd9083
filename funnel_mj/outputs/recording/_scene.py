"""MuJoCo geometry as static rerun chunks: geoms under ``world/<body>/<geom>``."""

from __future__ import annotations

import hashlib
from typing import Any

import mujoco
import numpy as np
import rerun as rr
from rerun.chunk import Chunk

from ._style import _MAX_VISUAL_GROUP, _PLANE_HALF, _PLANE_THICK


def _body_path(model: mujoco.MjModel, b: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
    return "world/" + rr.escape_entity_path_part(name)


def _geom_shape(model: mujoco.MjModel, g: int, rgba: np.ndarray) -> Any | None:
    gt, size = int(model.geom_type[g]), model.geom_size[g]
    T = mujoco.mjtGeom
    if gt == T.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
    if gt == T.mjGEOM_PLANE:
        hx, hy = (s if s > 0 else _PLANE_HALF for s in size[:2])
        return rr.Boxes3D(
            half_sizes=[[hx, hy, _PLANE_THICK]],
            centers=[[0.0, 0.0, -_PLANE_THICK]],
            colors=[[70, 72, 80, 255]],  # a dark floor: the arm stays visible against it
            fill_mode="solid",
        )
    if gt == T.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[rgba], fill_mode="solid")
    if gt == T.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
    if gt == T.mjGEOM_CAPSULE:  # rerun's capsule runs 0 -> L along z, MuJoCo's is centred
        return rr.Capsules3D(
            lengths=[2 * size[1]],
            radii=[size[0]],
            translations=[[0.0, 0.0, -size[1]]],
            colors=[rgba],
            fill_mode="solid",
        )
    if gt == T.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2 * size[1]], radii=[size[0]], colors=[rgba], fill_mode="solid"
        )
    if gt == T.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = model.mesh_vertadr[m], model.mesh_vertnum[m]
        fa, fn = model.mesh_faceadr[m], model.mesh_facenum[m]
        return rr.Mesh3D(
            vertex_positions=model.mesh_vert[va : va + vn],
            triangle_indices=model.mesh_face[fa : fa + fn],
            albedo_factor=rgba,
        )
    return None  # height fields and SDFs are not drawn


def _static_chunk(path: str, *archetypes: Any) -> Chunk:
    """One static row of ``archetypes`` at ``path``: ``rec.log(path, *archetypes, static=True)``."""
    cols = []
    for arch in archetypes:
        for batch in arch.as_component_batches():
            n = len(batch.as_arrow_array())
            cols.append(rr.ComponentColumn(batch.component_descriptor(), batch, lengths=[n]))
    return Chunk.from_columns(path, [], cols)


def _geometry(model: mujoco.MjModel) -> list[Chunk]:
    """Static chunks of the drawn geoms (a static geom-in-body pose on each) and the world axes."""
    chunks = [_static_chunk("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)]
    for g in range(model.ngeom):
        if model.geom_group[g] > _MAX_VISUAL_GROUP:
            continue
        mat = int(model.geom_matid[g])
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
        if rgba[3] <= 0:
            continue
        shape = _geom_shape(model, g, np.round(np.clip(rgba, 0, 1) * 255).astype(np.uint8))
        if shape is None:
            continue
        gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        body = _body_path(model, int(model.geom_bodyid[g]))
        path = f"{body}/{rr.escape_entity_path_part(gname)}"
        # Static geom-in-body pose on the child; the body entity keeps its temporal pose.
        local = rr.Transform3D(
            translation=model.geom_pos[g], quaternion=model.geom_quat[g][[1, 2, 3, 0]]
        )
        chunks.append(_static_chunk(path, local, shape))
    return chunks


_GEOMETRY_FIELDS = (
    "geom_type", "geom_size", "geom_pos", "geom_quat", "geom_bodyid", "geom_group", "geom_matid",
    "geom_rgba", "geom_dataid", "mat_rgba", "mesh_vertadr", "mesh_vertnum", "mesh_faceadr",
    "mesh_facenum", "mesh_vert", "mesh_face", "name_bodyadr", "name_geomadr", "names",
)  # fmt: skip


def model_key(model: mujoco.MjModel) -> str:
    """A digest of everything :func:`_geometry` reads from ``model`` (its cache key)."""
    h = hashlib.blake2b(digest_size=16)
    for field in _GEOMETRY_FIELDS:
        h.update(np.ascontiguousarray(getattr(model, field)).tobytes())
    return h.hexdigest()
