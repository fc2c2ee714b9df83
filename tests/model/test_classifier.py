"""The box classifier's pooling (RoIAlign in plain PyTorch) and projected sphere boxes."""

from __future__ import annotations

import pytest
import torch

from lvs6d.model.classifier import crop_pool, sphere_box_xyxy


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


# -- a classifier trained on the tiny rendered dataset, saved and loaded ------------------------

@pytest.fixture(scope="module")
def trained_classifier(tiny_dataset, tmp_path_factory):
    from lvs6d.model.classifier import save_box_classifier, train_box_classifier

    torch.set_num_threads(1)
    res = train_box_classifier(tiny_dataset, train_split="train", test_split="test", epochs=8, seed=0)
    path = save_box_classifier(tmp_path_factory.mktemp("cls") / "checkpoint.pt", res)
    return tiny_dataset, res, path


def _first_frame(root):
    """(left rgb (H, W, 3) uint8, K (3, 3), centres (N, 3) m, radii (N,) m, category ids (N,))
    of the first training frame, from the dataset's torch reader at its full size."""
    from lvs6d.data import ItemContents, StereoSceneDataset

    ds = StereoSceneDataset(root, split="train", min_visible_px=200, contents=ItemContents(with_shape_points=False))
    item = ds[0]
    rgb = (item["image_left"].permute(1, 2, 0).numpy() * 255).round().astype("uint8")
    o = item["objects"]
    return rgb, item["K"].numpy(), o["center_m"].numpy(), o["scale_m"].numpy(), o["category_id"].numpy()


def test_checkpoint_round_trip_gives_the_same_logits(trained_classifier):
    from lvs6d.model.checkpoint import load_checkpoint, load_classifier
    from lvs6d.model.classifier import ClassifierNamer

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


def test_crafted_checkpoint_is_refused_and_not_run(trained_classifier, tmp_path):
    from lvs6d.model.checkpoint import load_checkpoint, load_classifier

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
    ("layer", 99, "config layer must be an integer"),
    ("input_hw", [0, 10], "config input_hw"),
    ("n_classes", 1, "category_names"),           # names an id >= n_classes
])
def test_bad_classifier_config_names_file_and_key(trained_classifier, tmp_path, key, value, match):
    from lvs6d.model.checkpoint import load_checkpoint, load_classifier

    state = load_checkpoint(trained_classifier[2])
    state["config"] = {**state["config"], "input_hw": list(state["config"]["input_hw"]), key: value}
    torch.save(state, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match=rf"bad\.pt: .*{match}"):
        load_classifier(tmp_path / "bad.pt")


def test_a_detector_checkpoint_is_not_a_classifier(trained_classifier, tmp_path):
    from lvs6d.model.checkpoint import load_checkpoint, load_classifier, load_vae

    state = load_checkpoint(trained_classifier[2])
    state["config"] = dict(state["config"], input_hw=list(state["config"]["input_hw"]))
    state["kind"] = "unipr"
    torch.save(state, tmp_path / "other.pt")
    with pytest.raises(ValueError, match=r"other\.pt: a unipr checkpoint, expected a classifier one"):
        load_classifier(tmp_path / "other.pt")
    with pytest.raises(ValueError, match=r"checkpoint\.pt: a classifier checkpoint"):
        load_vae(trained_classifier[2])


def test_trained_classifier_beats_chance_on_its_training_objects(trained_classifier):
    from lvs6d.data import ItemContents, StereoSceneDataset
    from lvs6d.model.classifier import pooled_objects

    root, res, _ = trained_classifier
    ds = StereoSceneDataset(root, split="train", resize=res.input_hw, min_visible_px=0,
                            contents=ItemContents(with_shape_points=False))
    x, y = pooled_objects(res.model, ds)
    assert res.n_train == len(y) >= 3
    with torch.no_grad():
        acc = float((res.model.head(x).argmax(-1) == y).float().mean())
    majority = float(torch.bincount(y).max()) / len(y)
    assert acc > majority and acc > 1.0 / len(res.category_names)
    assert res.accuracy is None and res.n_test == 0      # the tiny dataset has no test split


def test_namer_chooses_only_named_categories(trained_classifier):
    from lvs6d.model.classifier import ClassifierNamer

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
