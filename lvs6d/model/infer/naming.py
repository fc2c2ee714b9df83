"""Naming the predicted objects: one :class:`Namer` interface over the three ways a category is found.

- :class:`CategoryNamer`: the category of the nearest latent of the training set (the
  checkpoint's latent bank), the default;
- :class:`CropNamer`: any ``f(crop_rgb) -> category`` on each object's projected box, e.g. CLIP
  zero-shot (:func:`clip_namer`, with a local open_clip checkpoint);
- :class:`ClassifierNamer`: the closed-set box classifier (:mod:`lvs6d.model.nets.classifier`)
  on each object's projected bounding sphere, all objects of an image in one pass, with the
  probability of the category (the score becomes objectness x it) and, when its head has them,
  box corrections and the categories' proportions (the box-correction and box-fit stages of
  :mod:`lvs6d.model.infer.postprocess` read :attr:`Namer.has_box_deltas` and
  :attr:`Namer.extent_prior`; no stage asks which kind of namer it has).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType

import numpy as np
import torch

from lvs6d.loaders.resize import resize_image, resize_K
from lvs6d.model.infer.detections import UNNAMED, PredictedObject, crop_box
from lvs6d.model.nets.classifier import BoxClassifier, apply_box_deltas, box_uvr, sphere_box_xyxy
from lvs6d.optional import optional_import


class Namer(ABC):
    """Names the objects of one image: :meth:`name` ``(objects, rgb, K) -> [(category, p)]``, one
    per object, ``p`` the category's probability in [0, 1] or None when the namer gives none
    (the score then stays objectness alone).

    Capabilities the post-processing stages read (a namer without them: the stage's ``auto``
    skips it, ``on`` is an error naming the option): :attr:`has_box_deltas` with
    :meth:`refined_spheres` (box correction), :attr:`extent_prior` (support-plane box fit).
    """

    @property
    def has_box_deltas(self) -> bool:
        """Whether :meth:`refined_spheres` moves objects (a classifier head regressing box deltas)."""
        return False

    extent_prior: Mapping[str, np.ndarray] = MappingProxyType({})
    """Category -> its sorted extents (3,) in bounding-sphere radii, largest first; empty: none."""

    @abstractmethod
    def name(self, objects: Sequence[PredictedObject], rgb: np.ndarray, K: np.ndarray) -> list[tuple[str, float | None]]:
        """(category, probability or None) of each of ``objects`` (left camera frame, metres),
        seen in ``rgb`` (H, W, 3) uint8 with intrinsics ``K`` (3, 3) pixels."""

    def name_over_scales(self, objects: Sequence[PredictedObject], rgb: np.ndarray, K: np.ndarray,
                         box_scales: Sequence[float] = (1.0,)) -> list[tuple[str, float | None]]:
        """:meth:`name`, each object read in its box scaled about its centre by each of ``box_scales``
        and the readings averaged (a test-time average over a detector's misjudged sizes). A namer
        that reads no box of its own (the latent bank) or gives no probabilities ignores the
        scales: this is :meth:`name`."""
        return self.name(objects, rgb, K)

    def refined_spheres(self, rgb: np.ndarray, K: np.ndarray, center_m: np.ndarray,
                        scale_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The spheres (centres (N, 3) m, radii (N,) m) moved by box corrections; unchanged here."""
        return np.asarray(center_m, np.float64).reshape(-1, 3), np.asarray(scale_m, np.float64).reshape(-1)


class CategoryNamer(Namer):
    """Names a latent by the category of its nearest training latent (Euclidean), from a
    checkpoint's ``extra`` (``latent_bank``: ``latent`` (M, C), ``category_id`` (M,);
    ``category_names``: id -> name); :data:`~lvs6d.model.infer.detections.UNNAMED` without a bank."""

    def __init__(self, extra: dict) -> None:
        bank = extra.get("latent_bank")
        self.names = {int(k): str(v) for k, v in (extra.get("category_names") or {}).items()}
        self.latent = None if bank is None else torch.as_tensor(np.asarray(bank["latent"]), dtype=torch.float32)
        self.category = None if bank is None else np.asarray(bank["category_id"])

    def __call__(self, latent: torch.Tensor) -> str:
        """The category of ``latent`` (C,)."""
        if self.latent is None or len(self.latent) == 0:
            return UNNAMED
        i = int(torch.cdist(latent[None].float().cpu(), self.latent)[0].argmin())
        return self.names.get(int(self.category[i]), str(int(self.category[i])))

    def name(self, objects: Sequence[PredictedObject], rgb: np.ndarray, K: np.ndarray) -> list[tuple[str, float | None]]:
        return [(self(torch.from_numpy(np.asarray(o.latent))), None) for o in objects]


class CropNamer(Namer):
    """Names each object by ``f(crop_rgb) -> category`` on its projected box (its mesh's, or its
    sphere's without a mesh; :func:`~lvs6d.model.infer.detections.crop_box`), e.g. :func:`clip_namer`."""

    def __init__(self, f: Callable[[np.ndarray], str]) -> None:
        self.f = f

    def name(self, objects: Sequence[PredictedObject], rgb: np.ndarray, K: np.ndarray) -> list[tuple[str, float | None]]:
        return [(self.f(crop_box(rgb, o.vertices_m, o.center_m, o.scale_m, K)), None) for o in objects]


def clip_namer(checkpoint: str, model_name: str, categories: list[str]) -> CropNamer:
    """A :class:`CropNamer` with an open_clip model from a local checkpoint (zero-shot over
    ``categories``)."""
    open_clip = optional_import("open_clip", purpose="--clip-checkpoint", pip="open_clip_torch")
    from PIL import Image

    model, _, preprocess = open_clip.create_model_and_transforms(model_name, pretrained=checkpoint)
    tok = open_clip.get_tokenizer(model_name)
    with torch.no_grad():
        text = model.encode_text(tok([f"a photo of a {c.replace('_', ' ')}" for c in categories]))
        text = text / text.norm(dim=-1, keepdim=True)

    def f(crop: np.ndarray) -> str:
        with torch.no_grad():
            im = model.encode_image(preprocess(Image.fromarray(crop))[None])
            im = im / im.norm(dim=-1, keepdim=True)
        return categories[int((im @ text.T).argmax())]
    return CropNamer(f)


class ClassifierNamer(Namer):
    """Names the objects of one image by a :class:`~lvs6d.model.nets.classifier.BoxClassifier`: ``f(rgb, K, center_m, scale_m)``
    with rgb (H, W, 3) uint8, K (3, 3) its intrinsics (pixels), centres (N, 3) metres in that
    camera's frame and bounding-sphere radii (N,) metres -> N category names, each one of
    ``category_names`` (ids without a name are never chosen). ``mirror_average`` (crop mode):
    names and box corrections from each crop and its mirror image averaged
    (:meth:`~lvs6d.model.nets.classifier.BoxClassifier.outputs`; measured on two development splits: APE 0.08-0.10 cm lower,
    AP25 the same or higher). ``extent_prior``: category -> its sorted extents in bounding-sphere
    radii (:func:`lvs6d.model.infer.boxfit.extent_prior_of`, the checkpoint's ``extra.extent_prior``)
    for the box fit; None: no box fit (the box-fit stage then has nothing to fit with)."""

    def __init__(self, model: BoxClassifier, category_names: dict[int, str], input_hw: tuple[int, int],
                 device: str = "cpu", mirror_average: bool = True, extent_prior: dict | None = None) -> None:
        self.model = model.eval().to(device)
        self.extent_prior = {str(c): np.asarray(e, float) for c, e in (extent_prior or {}).items()}
        self.names = dict(category_names)
        self.mirror_average = bool(mirror_average)
        self.input_hw = (int(input_hw[0]), int(input_hw[1]))
        self.device = device
        n = model.arch["n_classes"]
        self.allowed = torch.full((n,), float("-inf"), device=device)
        self.allowed[torch.as_tensor(sorted(self.names), dtype=torch.long)] = 0.0

    def _inputs(self, rgb: np.ndarray, K: np.ndarray, center_m: np.ndarray, scale_m: np.ndarray):
        """(image (1, 3, h, w), K of that image (3, 3), sphere boxes (N, 4) in it): the image
        resized (with K) as in training."""
        H, W = rgb.shape[:2]
        h, w = self.input_hw
        img = torch.from_numpy(resize_image(rgb, (h, w))).permute(2, 0, 1).float().div(255.0)[None].to(self.device)
        Kr = torch.as_tensor(resize_K(np.asarray(K, np.float64), (H, W), (h, w)), dtype=torch.float32,
                             device=self.device)
        c = torch.as_tensor(np.asarray(center_m, np.float64).reshape(-1, 3), dtype=torch.float32, device=self.device)
        s = torch.as_tensor(np.asarray(scale_m, np.float64).reshape(-1), dtype=torch.float32, device=self.device)
        return img, Kr, sphere_box_xyxy(c, s, Kr)

    @torch.no_grad()
    def logits(self, rgb: np.ndarray, K: np.ndarray, center_m: np.ndarray, scale_m: np.ndarray) -> torch.Tensor:
        """(N, n_classes) logits of the sphere boxes, the image resized (with K) as in training."""
        img, _, boxes = self._inputs(rgb, K, center_m, scale_m)
        return self.model.outputs(img, boxes, self.mirror_average)[0]

    @property
    def has_box_deltas(self) -> bool:
        """Whether the head regresses box corrections (:meth:`refined_spheres` moves objects)."""
        return self.model.has_box_deltas

    @torch.no_grad()
    def refined_spheres(self, rgb: np.ndarray, K: np.ndarray, center_m: np.ndarray,
                        scale_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The spheres (centres (N, 3) m, radii (N,) m, camera frame of ``K``) moved by the head's
        box deltas at their own depth: the centre's projection and the projected radius as the
        head reads them from the image; the depth is the detector's (the stereo refinement's
        business). Unchanged without box deltas."""
        c = np.asarray(center_m, np.float64).reshape(-1, 3)
        s = np.asarray(scale_m, np.float64).reshape(-1)
        if not self.has_box_deltas or not len(s):
            return c, s
        img, Kr, boxes = self._inputs(rgb, K, c, s)
        deltas = self.model.outputs(img, boxes, self.mirror_average)[1]
        uvr = box_uvr(apply_box_deltas(boxes, deltas)).double().cpu().numpy()
        k = Kr.double().cpu().numpy()
        z = c[:, 2]
        x, y = (uvr[:, 0] - k[0, 2]) * z / k[0, 0], (uvr[:, 1] - k[1, 2]) * z / k[1, 1]
        return np.stack([x, y, z], axis=-1), uvr[:, 2] * z / ((k[0, 0] + k[1, 1]) / 2)

    def __call__(self, rgb: np.ndarray, K: np.ndarray, center_m: np.ndarray, scale_m: np.ndarray) -> list[str]:
        return [name for name, _ in self.named(rgb, K, center_m, scale_m)]

    def name(self, objects: Sequence[PredictedObject], rgb: np.ndarray, K: np.ndarray) -> list[tuple[str, float | None]]:
        """All objects of the image in one pass, from their spheres (:meth:`named`)."""
        return self.name_over_scales(objects, rgb, K)

    def name_over_scales(self, objects: Sequence[PredictedObject], rgb: np.ndarray, K: np.ndarray,
                         box_scales: Sequence[float] = (1.0,)) -> list[tuple[str, float | None]]:
        """All objects of the image in one pass per scale, from their spheres (:meth:`named`)."""
        if not objects:
            return []
        return list(self.named(rgb, K, np.stack([o.center_m for o in objects]), np.array([o.scale_m for o in objects]),
                               box_scales))

    def named(self, rgb: np.ndarray, K: np.ndarray, center_m: np.ndarray,
              scale_m: np.ndarray, box_scales: Sequence[float] = (1.0,)) -> list[tuple[str, float]]:
        """(category, its probability) per object: the most likely named category of the mean of
        the probabilities read in the sphere boxes with their radii scaled by each of ``box_scales``
        (positive factors; ``(1.0,)``: the boxes as they are)."""
        s = np.asarray(scale_m, np.float64).reshape(-1)
        if len(s) == 0:
            return []
        if not box_scales or min(box_scales) <= 0:
            raise ValueError(f"box_scales must be positive factors, got {tuple(box_scales)}")
        # every scale's boxes in one pass: (S * N) crops, then the mean over the S readings
        k = np.asarray([float(x) for x in box_scales])
        c = np.tile(np.asarray(center_m, np.float64).reshape(-1, 3), (len(k), 1))
        logits = self.logits(rgb, K, c, (k[:, None] * s[None, :]).reshape(-1))
        prob = torch.softmax(logits + self.allowed, dim=-1).view(len(k), len(s), -1).mean(0)
        p, ids = prob.max(-1)
        return [(self.names[int(i)], float(q)) for i, q in zip(ids.cpu().tolist(), p.cpu().tolist())]


def build_namer(namer: Namer | Callable | None, extra: dict | None = None) -> Namer:
    """Factory: ``namer`` as a :class:`Namer`: itself, a plain ``f(crop_rgb) -> category`` as a
    :class:`CropNamer`, None as the :class:`CategoryNamer` of a checkpoint's ``extra``."""
    if namer is None:
        return CategoryNamer(extra or {})
    if isinstance(namer, Namer):
        return namer
    if callable(namer):
        return CropNamer(namer)
    raise TypeError(f"a namer must be a Namer or f(crop_rgb) -> category, got {type(namer).__name__}")
