"""k-fold splits (image-wise and object-wise), object ids, presets."""

from __future__ import annotations

import pytest

from graspdata.dataset import Sample
from graspdata.errors import DataError, UsageError
from graspdata.schema import GraspSet

pytest.importorskip("torch")

from graspdata.train.presets import PRESETS, preset  # noqa: E402
from graspdata.train.splits import kfold, object_ids  # noqa: E402


def _samples(ids):
    return [Sample(i, GraspSet.empty()) for i in ids]


def test_image_folds_partition_the_images():
    s = _samples([f"pcd{i:04d}" for i in range(23)])
    vals = [kfold(s, "image", 5, k, seed=3)[1] for k in range(5)]
    # 23 images in 5 folds: np.array_split sizes 5, 5, 5, 4, 4; every image validates once
    assert [len(v) for v in vals] == [5, 5, 5, 4, 4]
    assert sorted(i for v in vals for i in v) == list(range(23))
    tr, va = kfold(s, "image", 5, 2, seed=3)
    assert not set(tr) & set(va) and len(tr) + len(va) == 23
    assert kfold(s, "image", 5, 2, seed=3) == (tr, va)  # reproducible from the seed


def test_object_folds_keep_each_object_on_one_side():
    ids = [f"{scene}_{obj}" for obj in "abcdef" for scene in range(3)]
    s = _samples(ids)
    objs = object_ids(s)  # default regex: Jacquard's <scene>_<object>
    assert objs[:3] == ["a", "a", "a"]
    for k in range(3):
        tr, va = kfold(s, "object", 3, k, seed=0, objects=objs)
        assert len(va) == 6  # 6 objects in 3 folds: 2 objects × 3 scenes
        assert not {objs[i] for i in tr} & {objs[i] for i in va}


def test_object_ids_from_csv(tmp_path):
    f = tmp_path / "objects.csv"
    f.write_text("sample,object\npcd0000,mug\npcd0001,mug\n")
    assert object_ids(_samples(["pcd0000", "pcd0001"]), f) == ["mug", "mug"]
    with pytest.raises(DataError, match="1 samples have no object, e.g. 'pcd0002'"):
        object_ids(_samples(["pcd0000", "pcd0002"]), f)
    with pytest.raises(UsageError, match="does not match `object_regex`"):
        object_ids(_samples(["pcd0000"]))


def test_bad_fold_numbers():
    s = _samples(["a", "b", "c"])
    with pytest.raises(UsageError, match="3 images cannot make 5 folds"):
        kfold(s, "image", 5, 0)
    with pytest.raises(UsageError, match="`fold` must be in 0..2"):
        kfold(s, "image", 3, 3)
    assert kfold(s, "none", 5, 0) == ([0, 1, 2], [])


def test_paper_preset_is_the_published_protocol():
    p = PRESETS["paper"]
    assert (p.lr, p.batch_size, p.epochs, p.input_size) == (1e-3, 8, 200, 512)
    assert (p.model.backbone, p.model.attention, p.model.decoder) == (
        "resnet50",
        "eca-cbam",
        "gsconv",
    )
    q = preset("paper", decoder="conv", mu_size=0.5, epochs=3)
    assert q.model.decoder == "conv" and q.loss.size == 0.5 and q.epochs == 3
    with pytest.raises(UsageError, match="unknown backbone"):
        preset("paper", backbone="vgg16")


def test_negative_only_images_train_but_do_not_validate():
    from graspdata.train.loop import check_samples

    pos = Sample("a", GraspSet.from_params(10, 10, 8, 4, 0.0))
    neg = Sample("b", GraspSet.from_params(10, 10, 8, 4, 0.0, label=False))
    assert check_samples([pos, neg], "training", keep_empty=True) == [pos, neg]
    assert check_samples([pos, neg], "validation", keep_empty=False) == [pos]
    with pytest.raises(DataError, match="no positive grasps in its 1 samples"):
        check_samples([neg], "training", keep_empty=True)
