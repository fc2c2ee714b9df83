"""The box classifier: its pooling (RoIAlign in plain PyTorch), crops, projected sphere boxes,
box deltas, training, checkpoints and naming."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lvs6d.model.nets.classifier import apply_box_deltas, box_deltas, box_uvr, crop_pool, sphere_box_xyxy


def test_crop_pool_is_the_mean_of_bilinear_samples_in_each_bin():
    torch.manual_seed(0)
    # a map that is linear in x and y: a bilinear sample is exact, so each bin's mean is the
    # value at the bin centre (in cell coordinates, pixel centres at i + 0.5)
    h, w, stride = 6, 8, 4.0
    yy, xx = torch.meshgrid(torch.arange(h) + 0.5, torch.arange(w) + 0.5, indexing="ij")
    feat = torch.stack([xx, yy, 2 * xx - yy]).float()                              # (3, h, w)
    box = torch.tensor([[4.0, 6.0, 20.0, 18.0]])                                    # pixels
    got = crop_pool(feat, box, stride=stride, out=2)
    bx = box[0] / stride
    for i in range(2):
        for j in range(2):
            cx = bx[0] + (j + 0.5) / 2 * (bx[2] - bx[0])
            cy = bx[1] + (i + 0.5) / 2 * (bx[3] - bx[1])
            assert torch.allclose(got[0, :, i, j], torch.tensor([cx, cy, 2 * cx - cy]), atol=1e-5)


def test_sphere_box_is_the_projected_extent():
    K = torch.tensor([[500.0, 0, 320], [0, 400.0, 240], [0, 0, 1]])
    box = sphere_box_xyxy(torch.tensor([[0.1, -0.05, 1.0]]), torch.tensor([0.2]), K)
    assert torch.allclose(box, torch.tensor([[370 - 100.0, 220 - 80.0, 370 + 100.0, 220 + 80.0]]))


def test_box_deltas_invert_and_move_boxes_onto_their_targets():
    rng = np.random.default_rng(0)
    c = rng.uniform(50, 400, (20, 2))
    r = rng.uniform(5, 60, (20, 1))
    boxes = torch.as_tensor(np.hstack([c - r, c + r]), dtype=torch.float64)
    target = torch.as_tensor(np.hstack([c + rng.normal(0, 5, (20, 2)) - 1.3 * r, c + 1.3 * r]),
                             dtype=torch.float64)
    d = box_deltas(boxes, target)
    assert torch.allclose(box_uvr(apply_box_deltas(boxes, d)), box_uvr(target), atol=1e-9)
    assert torch.allclose(box_deltas(boxes, boxes), torch.zeros(20, 3, dtype=torch.float64))
    # a pure shift by half the half-size to the right: du = 0.5, no scale
    shifted = boxes + torch.as_tensor(np.hstack([r / 2, 0 * r, r / 2, 0 * r]))
    assert torch.allclose(box_deltas(boxes, shifted), torch.tensor([0.5, 0.0, 0.0], dtype=torch.float64).expand(20, 3))


def test_jitter_is_seeded_and_its_deltas_lead_back():
    from lvs6d.model.train.classifier_train import JITTER_CENTRE, jitter_boxes

    true = torch.tensor([[100.0, 80.0, 140.0, 120.0]]).repeat(4000, 1)
    a, b = jitter_boxes(true, np.random.default_rng(3)), jitter_boxes(true, np.random.default_rng(3))
    assert torch.equal(a, b) and not torch.equal(a, true)
    d = box_deltas(a, true)
    assert torch.allclose(box_uvr(apply_box_deltas(a, d)), box_uvr(true), atol=1e-3)
    # the centre moved by about JITTER_CENTRE radii (std) per axis
    assert float(box_deltas(true, a)[:, 0].std()) == pytest.approx(JITTER_CENTRE, rel=0.1)


def test_crops_are_the_box_context_resized():
    from lvs6d.model.nets.classifier import BoxClassifier, ClassifierArch

    m = BoxClassifier(n_classes=3, arch=ClassifierArch(mode="crop", crop_px=16, context=1.0, layer=2, pool=2))
    H, W = 60, 80
    yy, xx = torch.meshgrid(torch.arange(H) + 0.5, torch.arange(W) + 0.5, indexing="ij")
    image = torch.stack([xx, yy, xx + yy]).float()[None] / 200.0           # linear: bilinear is exact
    box = torch.tensor([[20.0, 10.0, 36.0, 26.0]])                          # 16 x 16 px: one pixel per output
    crop = m.crops(image, box)
    assert crop.shape == (1, 3, 16, 16)
    assert torch.allclose(crop[0, 0, 0, :] * 200, torch.arange(16) + 20.5, atol=1e-4)    # x of the pixel centres
    assert torch.allclose(crop[0, 1, :, 0] * 200, torch.arange(16) + 10.5, atol=1e-4)
    assert m.pooled(image, box).shape == (1, 24, 2, 2)      # block 2: 24 channels, pooled 2 x 2


# -- a classifier trained on the tiny rendered dataset, saved and loaded ------------------------

@pytest.fixture(scope="module")
def trained_classifier(tiny_dataset, tmp_path_factory):
    from lvs6d.model.train.classifier_train import ClassifierTraining, save_box_classifier, train_box_classifier

    torch.set_num_threads(1)
    res = train_box_classifier(tiny_dataset, train_split="train", test_split="test",
                               training=ClassifierTraining(epochs=120, seed=0, copies=6))
    path = save_box_classifier(tmp_path_factory.mktemp("cls") / "checkpoint.pt", res)
    return tiny_dataset, res, path


def _first_frame(root):
    """(left rgb (H, W, 3) uint8, K (3, 3), centres (N, 3) m, radii (N,) m, category ids (N,))
    of the first training frame, from the dataset's torch reader at its full size."""
    from lvs6d.loaders import ItemContents, StereoSceneDataset

    ds = StereoSceneDataset(root, split="train", min_visible_px=200, contents=ItemContents(with_shape_points=False))
    item = ds[0]
    rgb = (item["image_left"].permute(1, 2, 0).numpy() * 255).round().astype("uint8")
    o = item["objects"]
    return rgb, item["K"].numpy(), o["center_m"].numpy(), o["scale_m"].numpy(), o["category_id"].numpy()


def test_checkpoint_round_trip_gives_the_same_logits(trained_classifier):
    from lvs6d.model.infer.naming import ClassifierNamer
    from lvs6d.model.io.checkpoint import load_checkpoint, load_classifier

    root, res, path = trained_classifier
    model, cfg, state = load_classifier(path)
    assert state["kind"] == "classifier" and cfg["input_hw"] == res.input_hw
    assert state["extra"]["category_names"] == res.category_names
    assert load_checkpoint(path)["step"] == res.epochs
    rgb, K, c, s, _ = _first_frame(root)
    assert len(c) > 0
    before = ClassifierNamer(res.model, res.category_names, res.input_hw).logits(rgb, K, c, s)
    after = ClassifierNamer(model, state["extra"]["category_names"], cfg["input_hw"]).logits(rgb, K, c, s)
    assert before.shape == (len(c), max(res.category_names) + 1)
    assert torch.equal(before, after)
    # the category proportions of the training instances travel with it, for the box fit
    from lvs6d.model.infer.boxfit import extent_prior_of

    assert res.extent_prior == extent_prior_of(root, "train") and res.extent_prior
    assert {c: list(e) for c, e in state["extra"]["extent_prior"].items()} == \
        {c: list(e) for c, e in res.extent_prior.items()}


def test_bad_extent_prior_names_the_file(trained_classifier, tmp_path):
    import shutil

    from lvs6d.model.io.checkpoint import load_classifier, update_checkpoint

    _, _, path = trained_classifier
    bad = tmp_path / "bad.pt"
    shutil.copy(path, bad)
    update_checkpoint(bad, extra={"extent_prior": {"plate": [0.2, 2.0, 2.0]}})
    with pytest.raises(ValueError, match="bad.pt.*extent_prior.*largest first"):
        load_classifier(bad)


def test_crafted_checkpoint_is_refused_and_not_run(trained_classifier, tmp_path):
    from lvs6d.model.io.checkpoint import load_checkpoint, load_classifier

    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    state = load_checkpoint(trained_classifier[2])
    state["config"] = dict(state["config"], input_hw=list(state["config"]["input_hw"]))
    state["extra"]["hook"] = Payload()
    torch.save(state, tmp_path / "crafted.pt")
    with pytest.raises(ValueError, match=r"crafted\.pt: refused"):
        load_classifier(tmp_path / "crafted.pt")
    assert not marker.exists()


@pytest.mark.parametrize("key, value, match", [
    ("layer", 99, "classifier config: layer: 99 is above the maximum 15"),
    ("input_hw", [0, 10], "classifier config: input_hw: 0 is below the minimum 16"),
    ("n_classes", 1, "category_names"),           # names an id >= n_classes
    ("mode", "pixels", "classifier config: mode: 'pixels' is not one of roi, crop"),
    ("box_deltas", 2, "classifier config: box_deltas: expected bool, got 2"),
    ("context", 10.0, r"classifier config: context: 10.0 is above the maximum 4.0"),
    ("crop_px", 4, "classifier config: crop_px: 4 is below the minimum 16"),
    ("pool", 2.5, "classifier config: pool: expected int, got 2.5"),
    ("colour", 1, "classifier config: colour: unknown key"),
])
def test_bad_classifier_config_names_file_and_key(trained_classifier, tmp_path, key, value, match):
    from lvs6d.model.io.checkpoint import load_checkpoint, load_classifier

    state = load_checkpoint(trained_classifier[2])
    state["config"] = {**state["config"], "input_hw": list(state["config"]["input_hw"]), key: value}
    torch.save(state, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match=rf"bad\.pt: .*{match}"):
        load_classifier(tmp_path / "bad.pt")


def test_a_detector_checkpoint_is_not_a_classifier(trained_classifier, tmp_path):
    from lvs6d.model.io.checkpoint import load_checkpoint, load_classifier, load_vae

    state = load_checkpoint(trained_classifier[2])
    state["config"] = dict(state["config"], input_hw=list(state["config"]["input_hw"]))
    state["kind"] = "unipr"
    torch.save(state, tmp_path / "other.pt")
    with pytest.raises(ValueError, match=r"other\.pt: a unipr checkpoint, expected a classifier one"):
        load_classifier(tmp_path / "other.pt")
    with pytest.raises(ValueError, match=r"checkpoint\.pt: a classifier checkpoint"):
        load_vae(trained_classifier[2])


def test_trained_classifier_beats_chance_on_its_training_objects(trained_classifier):
    from lvs6d.loaders import ItemContents, StereoSceneDataset
    from lvs6d.model.train.classifier_train import object_features

    root, res, _ = trained_classifier
    ds = StereoSceneDataset(root, split="train", resize=res.input_hw, min_visible_px=0,
                            contents=ItemContents(with_shape_points=False))
    f = object_features(res.model, ds, np.random.default_rng(0))
    x, y = f.x.float(), f.y
    assert res.n_train == len(y) >= 3 and bool(f.exact.all())
    with torch.no_grad():
        acc = float((res.model.split(res.model.head(x))[0].argmax(-1) == y).float().mean())
    majority = float(torch.bincount(y).max()) / len(y)
    assert acc > majority and acc > 1.0 / len(res.category_names)
    assert res.accuracy is None and res.n_test == 0      # the tiny dataset has no test split


def test_namer_chooses_only_named_categories(trained_classifier):
    from lvs6d.model.infer.naming import ClassifierNamer

    root, res, _ = trained_classifier
    rgb, K, c, s, _ = _first_frame(root)
    full = ClassifierNamer(res.model, res.category_names, res.input_hw)
    names = full(rgb, K, c, s)
    assert len(names) == len(c) and set(names) <= set(res.category_names.values())
    # with one category named, every object gets it, whatever the logits prefer
    top = int(full.logits(rgb, K, c, s)[0].argmax())
    one = next(i for i in sorted(res.category_names) if i != top)
    only = ClassifierNamer(res.model, {one: res.category_names[one]}, res.input_hw)
    assert only(rgb, K, c, s) == [res.category_names[one]] * len(c)
    assert full(rgb, K, c[:0], s[:0]) == []


def test_names_over_box_scales_average_the_probabilities_of_each_scale(trained_classifier):
    from lvs6d.model.infer.naming import ClassifierNamer

    root, res, _ = trained_classifier
    rgb, K, c, s, _ = _first_frame(root)
    namer = ClassifierNamer(res.model, res.category_names, res.input_hw)
    assert namer.named(rgb, K, c, s, (1.0,)) == namer.named(rgb, K, c, s)
    scales = (0.8, 1.0, 1.25)
    # the average of the three readings, each the softmax of the scaled boxes' logits over the named categories
    mean = sum(torch.softmax(namer.logits(rgb, K, c, k * s) + namer.allowed, dim=-1) for k in scales) / 3
    p, ids = mean.max(-1)
    got = namer.named(rgb, K, c, s, scales)
    assert [n for n, _ in got] == [res.category_names[int(i)] for i in ids]
    np.testing.assert_allclose([q for _, q in got], p.numpy(), rtol=1e-6)
    # the scales change the reading: some object's probabilities differ from the plain box's
    assert not np.allclose([q for _, q in got], [q for _, q in namer.named(rgb, K, c, s)])
    with pytest.raises(ValueError, match="box_scales must be positive"):
        namer.named(rgb, K, c, s, (0.0, 1.0))


def test_refined_spheres_move_misplaced_objects_back(trained_classifier):
    """On its training frames, spheres misplaced the way a detector misplaces them (a fresh
    jitter) come back closer to the objects' true ones, at their own depth."""
    from lvs6d.model.infer.naming import ClassifierNamer
    from lvs6d.model.train.classifier_train import jitter_boxes

    root, res, _ = trained_classifier
    rgb, K, c, s, _ = _first_frame(root)
    Kt = torch.as_tensor(K, dtype=torch.float32)
    true = sphere_box_xyxy(torch.as_tensor(c, dtype=torch.float32), torch.as_tensor(s, dtype=torch.float32), Kt)
    errs_before, errs_after = [], []
    namer = ClassifierNamer(res.model, res.category_names, res.input_hw)
    assert namer.has_box_deltas
    for seed in range(4):
        uvr = box_uvr(jitter_boxes(true, np.random.default_rng(100 + seed))).double().numpy()
        z = c[:, 2]
        cj = np.stack([(uvr[:, 0] - K[0, 2]) * z / K[0, 0], (uvr[:, 1] - K[1, 2]) * z / K[1, 1], z], -1)
        sj = uvr[:, 2] * z / K[0, 0]
        c2, s2 = namer.refined_spheres(rgb, K, cj, sj)
        assert np.allclose(c2[:, 2], z) and np.all(s2 > 0)
        errs_before.append(np.linalg.norm(cj - c, axis=1) / s)
        errs_after.append(np.linalg.norm(c2 - c, axis=1) / s)
    assert np.mean(errs_after) < 0.8 * np.mean(errs_before)


def test_checkpoint_written_before_crop_mode_reads_as_roi(tiny_dataset, tmp_path):
    """A config without the crop-mode keys (an older checkpoint) loads as the RoI classifier it was."""
    from lvs6d.model.infer.naming import ClassifierNamer
    from lvs6d.model.io.checkpoint import load_checkpoint, load_classifier
    from lvs6d.model.nets.classifier import OPTIONAL_KEYS
    from lvs6d.model.train.classifier_train import ROI_ARCH, ClassifierTraining, save_box_classifier, train_box_classifier

    torch.set_num_threads(1)
    res = train_box_classifier(tiny_dataset, test_split=None, arch=ROI_ARCH,
                               training=ClassifierTraining(epochs=1, copies=1, input_hw=(150, 240)))
    state = load_checkpoint(save_box_classifier(tmp_path / "new.pt", res))
    state["config"] = {k: (list(v) if k == "input_hw" else v) for k, v in state["config"].items()
                       if k not in OPTIONAL_KEYS}
    torch.save(state, tmp_path / "old.pt")
    model, cfg, _ = load_classifier(tmp_path / "old.pt")
    assert cfg["mode"] == "roi" and not model.has_box_deltas
    rgb, K, c, s, _ = _first_frame(tiny_dataset)
    assert torch.equal(ClassifierNamer(model, res.category_names, cfg["input_hw"]).logits(rgb, K, c, s),
                       ClassifierNamer(res.model, res.category_names, res.input_hw).logits(rgb, K, c, s))


def test_mirror_average_is_the_mean_over_the_mirrored_image():
    """The mirror average of a crop head equals averaging its outputs on the image and on the
    image flipped left to right (boxes flipped with it, the horizontal correction negated)."""
    from lvs6d.model.nets.classifier import BoxClassifier, ClassifierArch

    torch.manual_seed(0)
    m = BoxClassifier(n_classes=4, arch=ClassifierArch(mode="crop", crop_px=32, layer=3, pool=2, box_deltas=True)).eval()
    with torch.no_grad():
        for p in m.head.parameters():
            p.normal_(0, 0.1)
    W = 96
    image = torch.rand(1, 3, 64, W)
    boxes = torch.tensor([[10.0, 8.0, 40.0, 38.0], [50.0, 20.0, 80.0, 50.0]])
    flipped = torch.stack([W - boxes[:, 2], boxes[:, 1], W - boxes[:, 0], boxes[:, 3]], -1)
    with torch.no_grad():
        la, da = m.outputs(image, boxes, mirror_average=True)
        l1, d1 = m.outputs(image, boxes)
        l2, d2 = m.outputs(image.flip(-1), flipped)
    assert torch.allclose(la, (l1 + l2) / 2, atol=1e-4)
    assert torch.allclose(da, (d1 + d2 * torch.tensor([-1.0, 1.0, 1.0])) / 2, atol=1e-4)
    assert not torch.allclose(l1, l2, atol=1e-3)        # the mirror is another input
