"""Constants of the image backbones, shared by :mod:`~lvs6d.model.nets.backbone` and
:mod:`~lvs6d.model.nets.dinov2` (a module of their own, so that neither imports the other for them).
"""

from __future__ import annotations

# Side of a ViT / DINOv2 patch token, pixels.
PATCH = 14
# ImageNet statistics (DINOv2 was trained with them; the from-scratch ViT uses them too): per-channel
# mean and standard deviation of RGB in [0, 1].
MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)
