"""Batching :class:`~lvs6d.loaders.stereo_dataset.StereoSceneDataset` items with varying object counts.

Frame-level tensors (images, K, baseline, depth) are stacked along a new batch axis. Per-object
fields are *not* padded: ``batch["objects"]`` is a list with one dict per frame, each holding
(N_b, ...) tensors, as DETR passes its ``targets`` to the matcher. A frame with no objects
contributes a dict of (0, ...) tensors.
"""

from __future__ import annotations

from collections.abc import Sequence

from lvs6d.loaders.optional_torch import require_torch

# Frame-level keys stacked along the batch axis, when present in the items.
STACKED_KEYS = ("image_left", "image_right", "K", "baseline_m", "scene_id", "im_id",
                "depth_left", "depth_right", "disparity_left", "disparity_right",
                "occlusion_left", "occlusion_right")


def collate_stereo(batch: Sequence[dict]) -> dict:
    """Collate a list of dataset items into one batch.

    Parameters
    ----------
    batch : sequence of dict
        Items of :class:`~lvs6d.loaders.stereo_dataset.StereoSceneDataset` (same image size).

    Returns
    -------
    dict
        ``image_left``, ``image_right`` : (B, 3, H, W) float32 in [0, 1];
        ``K`` : (B, 3, 3) float32; ``baseline_m`` : (B,) float32; ``scene_id``, ``im_id`` :
        (B,) int64; ``depth_left``, ``depth_right`` : (B, 1, H, W) float32 metres (if the items
        have them); ``disparity_left``, ``disparity_right`` : (B, 1, H, W) float32 pixels and
        ``occlusion_left``, ``occlusion_right`` : (B, 1, H, W) bool (if the items have them);
        ``camera_effects`` : list of B dicts (if the items have them); ``n_objects`` : (B,)
        int64; ``objects`` : list of B dicts of (N_b, ...) tensors, unpadded (see the item
        docstring for their keys).
    """
    torch = require_torch("collate_stereo")
    if not batch:
        raise ValueError("collate_stereo: empty batch")
    sizes = {tuple(item["image_left"].shape) for item in batch}
    if len(sizes) != 1:
        raise ValueError(f"collate_stereo: frames of different sizes {sorted(sizes)}; "
                         "build the dataset with resize=(H, W)")
    out = {k: torch.stack([item[k] for item in batch]) for k in STACKED_KEYS if k in batch[0]}
    out["objects"] = [item["objects"] for item in batch]
    if "camera_effects" in batch[0]:
        out["camera_effects"] = [item["camera_effects"] for item in batch]  # plain data, per frame
    out["n_objects"] = torch.tensor([len(item["objects"]["obj_id"]) for item in batch],
                                    dtype=torch.int64)  # (B,)
    return out
