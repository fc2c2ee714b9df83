"""Shading geometry shared by the RGB backends, so pyrender and Cycles shade a mesh alike.

- :func:`smooth_geometry` splits a mesh at creases sharper than :data:`SMOOTH_ANGLE_DEG` (the
  grouping of ``trimesh.graph.smooth_shade``, vectorised), with smooth normals within a group;
- :func:`light_pose` is the pose of a directional light shining along a direction.
"""

from __future__ import annotations

import numpy as np

SMOOTH_ANGLE_DEG = 30.0     # creases sharper than this keep hard (split) normals
FACET_MIN_AREA_FRACTION = 0.1   # planar facets larger than this share of the area stay flat


def light_pose(direction) -> np.ndarray:
    """(4, 4) pose whose -z axis points along ``direction`` (world, from the light outwards)."""
    z = -np.asarray(direction, dtype=np.float64)
    z /= np.linalg.norm(z)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    return T


def smooth_geometry(mesh, angle_rad: float):
    """Split ``mesh`` at creases as ``trimesh.graph.smooth_shade`` does (up to ~10x faster, on
    meshes of many parts): faces form groups (large planar facets alone, the rest joined across edges
    flatter than ``angle_rad``) and each (vertex, group) pair becomes one output vertex.

    A textured mesh (``TextureVisuals``) is split at its texture seams: its faces are grouped
    and its normals averaged on the surface with coincident vertices merged, so a seam shades
    smoothly, while the output keeps one vertex per (original vertex, group) for its UV.

    Returns (src (V',) int64: original vertex of each output vertex; faces (F, 3) int64, in
    ``mesh``'s face order; normals (V', 3) float64: angle-weighted within each group, unit).
    """
    import trimesh
    geo, merged_of = mesh, None
    if getattr(mesh.visual, "kind", None) == "texture":
        uniq, merged_of = np.unique(np.asarray(mesh.vertices), axis=0, return_inverse=True)
        merged_of = merged_of.reshape(-1)
        if len(uniq) < len(mesh.vertices):   # seams to close
            geo = trimesh.Trimesh(uniq, merged_of[mesh.faces], process=False, validate=False)
        else:
            merged_of = None
    group = _face_groups(geo, angle_rad)
    n_groups = int(group.max()) + 1
    gkeys, ginv = np.unique(geo.faces * n_groups + group[:, None], return_inverse=True)
    gnormals = trimesh.geometry.weighted_vertex_normals(len(gkeys), ginv.reshape(-1, 3), geo.face_normals,
                                                        geo.face_angles)
    if merged_of is None:
        return gkeys // n_groups, ginv.reshape(-1, 3), gnormals
    keys, inverse = np.unique(mesh.faces * n_groups + group[:, None], return_inverse=True)
    # Each output vertex (original vertex, group) takes the normal of (merged vertex, group).
    at = np.searchsorted(gkeys, merged_of[keys // n_groups] * n_groups + keys % n_groups)
    return keys // n_groups, inverse.reshape(-1, 3), gnormals[at]


def _face_groups(mesh, angle_rad: float) -> np.ndarray:
    """(F,) int64 smoothing group of each face (see :func:`smooth_geometry`)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    n_faces = len(mesh.faces)
    group = np.full(n_faces, -1, dtype=np.int64)
    areas = mesh.area_faces
    min_area = FACET_MIN_AREA_FRACTION * mesh.area     # once: trimesh re-hashes on every access
    facets = [f for f in mesh.facets if areas[f].sum() > min_area]
    for k, f in enumerate(facets):
        group[f] = k
    adj = mesh.face_adjacency[mesh.face_adjacency_angles < angle_rad]       # (E, 2) faces
    adj = adj[(group[adj] < 0).all(axis=1)]
    graph = coo_matrix((np.ones(len(adj)), (adj[:, 0], adj[:, 1])), shape=(n_faces, n_faces))
    _, comp = connected_components(graph, directed=False)                   # (F,)
    free = group < 0
    group[free] = len(facets) + comp[free]
    return group
