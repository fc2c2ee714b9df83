"""The renderer interface: one small class every RGB backend implements.

A backend turns a :class:`~lvs6d.scene.data.Scene` (plain data) plus the objects' assets into
8-bit sRGB images. Ground truth (depth, masks, gt_info) is not a backend's business: it comes
from :mod:`lvs6d.render.groundtruth`, shared by all backends.

Every backend follows the dataset's pixel convention (OpenCV: pixel (i, j) has its centre at
(u, v) = (i, j)), so a model point X_cam lands at pixel round(K X_cam / Z) in its image.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from lvs6d.catalogue.base import ObjectAsset
from lvs6d.scene.data import Intrinsics, Scene


@dataclass(frozen=True, eq=False)
class StereoRGB:
    """One rendered stereo pair.

    left, right : (H, W, 3) uint8
        sRGB images of the left and right cameras.
    """

    left: np.ndarray
    right: np.ndarray


class Renderer(ABC):
    """An RGB backend. Use as a context manager, or call :meth:`close` when done."""

    name: str = "abstract"

    @abstractmethod
    def render_view(self, scene: Scene, assets: Mapping[int, ObjectAsset],
                    T_world_from_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """Render ``scene`` from one camera.

        Parameters
        ----------
        scene : Scene
        assets : Mapping[int, ObjectAsset]
            obj_id -> asset, for every obj_id in ``scene.objects``.
        T_world_from_cam : (4, 4) float64
            Camera pose, OpenCV camera frame -> world, metres.
        intrinsics : Intrinsics
            The image is ``width_px`` x ``height_px``; OpenCV pixel centres.

        Returns
        -------
        (H, W, 3) uint8
            sRGB.
        """

    def render_pair(self, scene: Scene, frame_index: int,
                    assets: Mapping[int, ObjectAsset]) -> StereoRGB:
        """Render both views of ``scene.frames[frame_index]`` with the scene's rig."""
        frame, rig = scene.frames[frame_index], scene.rig
        return StereoRGB(
            left=self.render_view(scene, assets, frame.T_world_from_cam(rig, "left"), rig.intrinsics),
            right=self.render_view(scene, assets, frame.T_world_from_cam(rig, "right"), rig.intrinsics))

    def close(self) -> None:
        """Release what the backend holds (contexts, GPU buffers); the default holds nothing."""

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
