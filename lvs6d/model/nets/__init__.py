"""The UniPR networks as torch modules: backbones (ViT, DINOv2, EfficientNet-Lite0), the triplane
encoder, the DETR decoder, heads, proposals, the shape VAE, the detector that joins them, and the
box classifier's module (with the checks of its checkpoint config).

The lowest role of :mod:`lvs6d.model`: imports :mod:`lvs6d.model.config` and nothing else of the
model package (``tests/test_architecture.py``).
"""
