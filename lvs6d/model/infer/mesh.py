"""Mesh extraction from the VAE's occupancy field: marching cubes over a grid in the unit ball.

The occupancy logits of one latent are evaluated on a regular grid over [-1, 1]^3 (cells
outside the unit ball are set outside: the spherical voxel space holds every shape inside it),
then PyMCubes (``pymcubes``, in the ``model`` extra) extracts the iso-surface at
``mesh_iso_logit`` (0 by default, i.e. the occupancy-0.5 surface; -2 in the authors' release).
Vertices come back in the unit-ball frame of the latent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from lvs6d.optional import optional_import

# Smallest share of the in-ball cells a mesh encloses (see fallback_level).
MIN_FRACTION = 0.01
# Logit value of grid points outside the unit ball.
OUTSIDE = -20.0
# Coarse-to-fine decoding (occupancy_grids): a coarse cell is refined when a corner lies within
# this many logits of the iso level (besides a sign change among its corners). 0.5 and no
# dilation of the refined cells evaluate ~51 % of the in-ball points with every sign on 40
# latents of a 1920 x 1200 test render as on the full grid (1.0 with a one-cell dilation: 86 %).
BAND_MARGIN_LOGIT = 0.5
# Query points per decoder call: a few thousand keep the decoder's (Q, 4 W) activations in the
# cache (on 2 cores ~2x faster per point than 32k at a time; benchmarks/predict_speed.py).
QUERY_CHUNK = 4096


def _mcubes():
    return optional_import("mcubes", purpose="mesh extraction", package="PyMCubes", extra="model",
                           pip="pymcubes")


@dataclass(frozen=True)
class UnitMesh:
    """A triangle mesh in the unit-ball frame.

    vertices : (V, 3) float64, unit-ball frame; faces : (F, 3) int64, outward (counter-clockwise).
    """

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def empty(self) -> bool:
        return len(self.faces) == 0


def grid_points(resolution: int) -> np.ndarray:
    """(R, R, R, 3) float32 cell corners of a regular grid over [-1, 1]^3, index order (x, y, z)."""
    t = np.linspace(-1.0, 1.0, resolution, dtype=np.float32)
    return np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1)


@torch.no_grad()
def occupancy_grid(vae, latent: torch.Tensor, resolution: int, chunk: int = QUERY_CHUNK) -> np.ndarray:
    """Occupancy logits (R, R, R) float32 of ``latent`` (C,) on :func:`grid_points`; outside the ball -20.

    Every in-ball grid point is evaluated (the reference :func:`occupancy_grids` is held to)."""
    pts = torch.from_numpy(grid_points(resolution).reshape(-1, 3)).to(latent.device)   # (R^3, 3)
    tokens = vae.decode_tokens(latent[None])                                            # (1, L, W)
    return _evaluate(vae, tokens[0], pts, pts.norm(dim=-1) <= 1.0, chunk).view(
        resolution, resolution, resolution).cpu().numpy()


def _evaluate(vae, tokens: torch.Tensor, pts: torch.Tensor, mask: torch.Tensor, chunk: int) -> torch.Tensor:
    """Logits (P,) of ``tokens`` (L, W) at the points ``pts`` (P, 3) where ``mask`` (P,) is set; OUTSIDE elsewhere."""
    logits = torch.full((len(pts),), OUTSIDE, device=pts.device)
    idx = torch.nonzero(mask)[:, 0]
    for s in range(0, len(idx), chunk):
        i = idx[s:s + chunk]
        logits[i] = vae.query_tokens(tokens[None], pts[i][None])[0]
    return logits


def _coarse_indices(resolution: int) -> np.ndarray:
    """Every other grid index and the last one: the coarse grid's corners in fine indices."""
    return np.unique(np.r_[np.arange(0, resolution, 2), resolution - 1])


@torch.no_grad()
def occupancy_grids(vae, latents: torch.Tensor, resolution: int, iso_logit: float = 0.0,
                    margin: float = BAND_MARGIN_LOGIT, chunk: int = QUERY_CHUNK) -> list[np.ndarray]:
    """Occupancy logits (R, R, R) float32 of each of ``latents`` (N, C) on :func:`grid_points`,
    evaluated coarse to fine: the decoder's tokens of all latents in one batch, then every other
    grid point, then the full grid only in the coarse cells where the surface can be (a sign
    change at ``iso_logit`` among a cell's corners, or a corner within ``margin`` logits of it).
    Elsewhere a point gets the value of its cell's first corner, which has the sign every corner
    of that cell has: marching cubes then sees the same crossings as on the full grid, unless the
    surface crosses into such a cell by less than ``margin`` logits or a feature thinner than two
    grid steps lies wholly inside one (``tests/model/test_mesh.py`` holds the bundled model's
    meshes to the full grid). Outside the ball -20, as :func:`occupancy_grid`.
    """
    R = int(resolution)
    if len(latents) == 0:
        return []
    device = latents.device
    tokens = vae.decode_tokens(latents)                                                # (N, L, W)
    fine = torch.from_numpy(grid_points(R).reshape(-1, 3)).to(device)                  # (R^3, 3)
    inside = (fine.norm(dim=-1) <= 1.0).view(R, R, R)
    ci = _coarse_indices(R)
    if len(ci) < 3 or R < 8:                                                           # too small to save anything
        return [_evaluate(vae, tokens[n], fine, inside.reshape(-1), chunk).view(R, R, R).cpu().numpy()
                for n in range(len(latents))]
    cidx = torch.as_tensor(ci, device=device)
    coarse_pts = fine.view(R, R, R, 3)[cidx][:, cidx][:, :, cidx].reshape(-1, 3)
    coarse_in = inside[cidx][:, cidx][:, :, cidx].reshape(-1)
    # which coarse cell each fine index lies in (the last index belongs to the last cell)
    cell_of = np.minimum(np.searchsorted(ci, np.arange(R), side="right") - 1, len(ci) - 2)
    # and the cell ending at it (a coarse corner belongs to the cells on both of its sides)
    cell_before = np.maximum(np.searchsorted(ci, np.arange(R), side="left") - 1, 0)
    first = torch.as_tensor(cell_of, device=device)
    # the coarse grid of every latent in one batch
    cq = torch.nonzero(coarse_in)[:, 0]
    coarse = torch.full((len(latents), len(coarse_pts)), OUTSIDE, device=device)
    per = max(1, chunk // max(len(cq), 1))
    for s in range(0, len(latents), per):
        coarse[s:s + per, cq] = vae.query_tokens(tokens[s:s + per], coarse_pts[cq][None].expand(len(tokens[s:s + per]), -1, -1))
    out = []
    for n in range(len(latents)):
        g = coarse[n].view(len(ci), len(ci), len(ci))
        m = len(ci) - 1
        corners = torch.stack([g[a:m + a, b:m + b, c:m + c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
        up = corners > iso_logit
        active = (up.any(0) & ~up.all(0)) | ((corners - iso_logit).abs() < margin).any(0)       # (m, m, m)
        act = active.cpu().numpy()
        sel = np.zeros((R, R, R), bool)
        for cx in (cell_of, cell_before):
            for cy in (cell_of, cell_before):
                for cz in (cell_of, cell_before):
                    sel |= act[cx[:, None, None], cy[None, :, None], cz[None, None, :]]
        evaluate = torch.from_numpy(sel).to(device) & inside
        vals = _evaluate(vae, tokens[n], fine, evaluate.reshape(-1), chunk).view(R, R, R)
        base = g[first[:, None, None], first[None, :, None], first[None, None, :]]    # the cell's first corner
        grid = torch.where(evaluate, vals, torch.where(inside, base, torch.full_like(base, OUTSIDE)))
        out.append(grid.cpu().numpy())
    return out


def fallback_level(grid: np.ndarray, iso_logit: float, min_fraction: float = MIN_FRACTION) -> float:
    """The level to extract ``grid`` at: ``iso_logit``, or, when fewer than ``min_fraction`` of the
    cells inside the unit ball are above it (a latent the decoder reads as nearly empty, as a
    briefly trained detector's often are), the level that keeps that fraction inside: the
    ``min_fraction`` highest-scoring cells, the decoder's best guess of where the object is.
    A detection so always gets a mesh."""
    inside = grid[grid > -20.0]
    if inside.size == 0:
        return float(iso_logit)
    if np.mean(inside > iso_logit) >= min_fraction:
        return float(iso_logit)
    level = float(np.quantile(inside, 1.0 - min_fraction))
    return level if level < inside.max() else float(np.nextafter(inside.max(), -np.inf))


def extract_mesh(vae, latent: torch.Tensor, resolution: int = 64, iso_logit: float = 0.0) -> UnitMesh:
    """Marching cubes of ``latent`` (C,) at the ``iso_logit`` level (0: occupancy 0.5; the
    authors extract at -2, occupancy 0.12, a slightly fuller surface), lowered by
    :func:`fallback_level` when almost nothing would be inside; empty only when the whole
    field is constant. The field is evaluated coarse to fine (:func:`extract_meshes`)."""
    return extract_meshes(vae, latent[None], resolution, iso_logit)[0]


def extract_meshes(vae, latents: torch.Tensor, resolution: int = 64, iso_logit: float = 0.0,
                   coarse_to_fine: bool = True) -> list[UnitMesh]:
    """:func:`extract_mesh` of each of ``latents`` (N, C), their fields decoded together
    (:func:`occupancy_grids`; ``coarse_to_fine=False``: every grid point, :func:`occupancy_grid`).
    A field that needs :func:`fallback_level` is evaluated on the full grid (its level is a
    quantile of all in-ball values)."""
    grids = (occupancy_grids(vae, latents, resolution, iso_logit) if coarse_to_fine
             else [occupancy_grid(vae, z, resolution) for z in latents])
    out = []
    for z, grid in zip(latents, grids):
        level = fallback_level(grid, iso_logit)
        if coarse_to_fine and level != float(iso_logit):
            grid = occupancy_grid(vae, z, resolution)
            level = fallback_level(grid, iso_logit)
        out.append(_marching_cubes(grid, level, resolution))
    return out


def _marching_cubes(grid: np.ndarray, iso_logit: float, resolution: int) -> UnitMesh:
    if grid.max() <= iso_logit or grid.min() >= iso_logit:
        return UnitMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    # Pad with "outside" so that shapes touching the grid border still close.
    padded = np.pad(grid, 1, constant_values=OUTSIDE)
    v, f = _mcubes().marching_cubes(padded.astype(np.float64), float(iso_logit))
    step = 2.0 / (resolution - 1)
    vertices = (v - 1.0) * step - 1.0                                       # grid index -> [-1, 1]
    faces = np.asarray(f, np.int64)  # PyMCubes winds outward for "inside = positive" (tested)
    return UnitMesh(vertices.astype(np.float64), np.ascontiguousarray(faces))


def build_mesh_extractor(cfg):
    """Factory: ``f(vae, latent) -> UnitMesh`` at the config's ``mesh_resolution`` and ``mesh_iso_logit``."""
    res, iso = int(cfg.mesh_resolution), float(getattr(cfg, "mesh_iso_logit", 0.0))
    return lambda vae, latent: extract_mesh(vae, latent, res, iso)
