"""`graspdata export --onnx`: onnxruntime on CPU gives the torch model's head maps (within
1e-4) and the same decoded grasps; the metadata states the preprocessing."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx", reason="ONNX export needs the onnx extra (graspdata[onnx])")
ort = pytest.importorskip("onnxruntime", reason="the check runs the model with onnxruntime")

from conftest import run_cli  # noqa: E402

from graspdata.train.checkpoint import CKPT_FORMAT, save_checkpoint  # noqa: E402
from graspdata.train.decode import decode  # noqa: E402
from graspdata.train.model import STRIDE, GRCenterNet, ModelConfig  # noqa: E402
from graspdata.train.predict import image_batches  # noqa: E402

# torch's TorchScript ONNX exporter warns about its own internals (not graspdata's concern)
pytestmark = pytest.mark.filterwarnings("ignore:The feature will be removed:DeprecationWarning")


def checkpoint(path, channels="rgb", size=64):
    """A checkpoint with perturbed weights (distinct peaks), as train writes it."""
    torch.manual_seed(0)
    cfg = ModelConfig("resnet18", "eca-cbam", "gsconv", "sincos", channels=channels)
    model = GRCenterNet(cfg).eval()
    with torch.no_grad():
        for p in model.heads.parameters():
            p.add_(0.05 * torch.randn_like(p))
    save_checkpoint(
        path,
        {
            "format": CKPT_FORMAT,
            "model_config": cfg.to_dict(),
            "input_size": size,
            "stride": STRIDE,
            "state_dict": model.state_dict(),
        },
    )
    return model


@pytest.mark.slow
def test_onnx_matches_torch_and_states_its_preprocessing(sample_data, tmp_path):
    model = checkpoint(tmp_path / "best.pt")
    code, out = run_cli("export", tmp_path / "best.pt", "--onnx", tmp_path / "m.onnx")
    assert code == 0, out
    proto = onnx.load(str(tmp_path / "m.onnx"))
    meta = {p.key: p.value for p in proto.metadata_props}
    assert meta["graspdata.input_size"] == "64" and meta["graspdata.channels"] == "rgb"
    assert json.loads(meta["graspdata.mean"]) == [0.485, 0.456, 0.406]  # ImageNet's
    assert json.loads(meta["graspdata.std"]) == [0.229, 0.224, 0.225]
    assert "S / max(W, H)" in meta["graspdata.letterbox"]
    assert json.loads(meta["graspdata.outputs"]) == ["hm", "off", "size", "angle"]

    items = [(f"pcd000{i}", sample_data / "cornell" / f"pcd000{i}r.png", None) for i in (0, 1, 2)]
    _, x, _ = next(image_batches(items, 64, 3))
    sess = ort.InferenceSession(str(tmp_path / "m.onnx"), providers=["CPUExecutionProvider"])
    got = dict(
        zip(["hm", "off", "size", "angle"], sess.run(None, {"input": x.numpy()}), strict=True)
    )
    with torch.no_grad():
        ref = model(x)
    for k in ref:
        np.testing.assert_allclose(got[k], ref[k].numpy(), atol=1e-4, rtol=0)
    a = decode({k: torch.from_numpy(v) for k, v in got.items()}, "sincos", k=5)
    b = decode(ref, "sincos", k=5)
    for ra, rb in zip(a, b, strict=True):
        assert len(ra) == 5
        torch.testing.assert_close(ra, rb, atol=1e-3, rtol=0)

    # an existing output is kept unless --overwrite
    code, out = run_cli("export", tmp_path / "best.pt", "--onnx", tmp_path / "m.onnx")
    assert code == 2 and "exists" in out


@pytest.mark.slow
def test_rgbd_export_takes_four_channels(tmp_path):
    checkpoint(tmp_path / "d.pt", channels="rgbd")
    code, out = run_cli("export", tmp_path / "d.pt", "--onnx", tmp_path / "d.onnx")
    assert code == 0, out
    sess = ort.InferenceSession(str(tmp_path / "d.onnx"), providers=["CPUExecutionProvider"])
    (inp,) = sess.get_inputs()
    assert inp.shape[1:] == [4, 64, 64]
    meta = sess.get_modelmeta().custom_metadata_map
    assert meta["graspdata.channels"] == "rgbd"
    assert json.loads(meta["graspdata.channel_order"]) == ["R", "G", "B", "D"]
    hm = sess.run(["hm"], {"input": np.zeros((2, 4, 64, 64), np.float32)})[0]
    assert hm.shape == (2, 1, 16, 16)  # batch is dynamic, stride 4
