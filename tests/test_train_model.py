"""Structure of the G-RCenterNet model: shapes, heads, attention kernels, torchvision keys."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from graspdata.errors import DataError  # noqa: E402
from graspdata.train.attention import CBAM, ECAChannelAttention, eca_kernel_size  # noqa: E402
from graspdata.train.backbones import build_backbone, load_backbone_weights  # noqa: E402
from graspdata.train.decoder import GSConv, channel_shuffle  # noqa: E402
from graspdata.train.model import GRCenterNet, ModelConfig, load_model_state  # noqa: E402

torch.set_num_threads(1)


def test_512_input_shapes_resnet50():
    model = GRCenterNet(ModelConfig("resnet50", "eca-cbam", "gsconv")).eval()
    seen = {}

    def keep(name):
        def hook(module, inputs, output):
            seen[name] = output.shape  # returns None: the output is not replaced

        return hook

    model.att_out.register_forward_hook(keep("backbone"))
    model.decoder.register_forward_hook(keep("decoder"))
    with torch.no_grad():
        out = model(torch.randn(1, 3, 512, 512))
    # 512 / 32 = 16 at the last ResNet50 stage (2048 ch); three ×2 upsamplings: 16·8 = 128.
    assert tuple(seen["backbone"]) == (1, 2048, 16, 16)
    assert tuple(seen["decoder"]) == (1, 64, 128, 128)
    assert {k: v.shape[1] for k, v in out.items()} == {"hm": 1, "off": 2, "size": 2, "angle": 1}
    assert all(v.shape[2:] == (128, 128) for v in out.values())


@pytest.mark.parametrize("backbone,channels", [("resnet18", 512), ("mobilenet_v2", 1280)])
def test_other_backbones_reach_stride_4(backbone, channels):
    model = GRCenterNet(ModelConfig(backbone, "none", "conv", "sincos")).eval()
    assert model.backbone.out_channels == channels
    with torch.no_grad():
        out = model(torch.randn(1, 3, 64, 64))
    # sincos: two angle channels (cos 2θ, sin 2θ); 64 px / 4 = 16.
    assert out["angle"].shape == (1, 2, 16, 16)
    assert out["hm"].shape == (1, 1, 16, 16)


def test_eca_kernel_rule():
    # k = int((log2 C + 1) / 2), +1 if even: 64 → 3.5 → 3; 2048 → 6 → 7; 512 → 5; 32 → 3.
    assert eca_kernel_size(64) == 3
    assert eca_kernel_size(2048) == 7
    assert eca_kernel_size(512) == 5
    assert eca_kernel_size(32) == 3
    model = GRCenterNet(ModelConfig("resnet50", "eca-cbam", "conv"))
    assert model.att_stem.channel.conv.kernel_size == (3,)
    assert model.att_out.channel.conv.kernel_size == (7,)


def test_eca_channel_attention_is_a_shared_1d_conv():
    att = ECAChannelAttention(64)
    assert sum(p.numel() for p in att.parameters()) == 3  # one 1-D kernel, no FC layers
    x = torch.randn(2, 64, 5, 5)
    with torch.no_grad():
        att.conv.weight.zero_()
    # zero kernel → sigmoid(0) = 0.5 on every channel
    assert torch.allclose(att(x), 0.5 * x)


def test_spatial_attention_follows_channel_attention():
    cbam = CBAM(8, channel="eca")
    with torch.no_grad():
        cbam.channel.conv.weight.zero_()
        cbam.spatial.conv.weight.zero_()
    x = torch.randn(1, 8, 4, 4)
    # both attentions give 0.5 everywhere: output = 0.25 x
    assert torch.allclose(cbam(x), 0.25 * x)


def test_channel_shuffle_interleaves():
    x = torch.arange(6.0).view(1, 6, 1, 1)
    assert channel_shuffle(x, 2).flatten().tolist() == [0, 3, 1, 4, 2, 5]


def test_gsconv_has_fewer_parameters_than_dense():
    g = GSConv(256, 128)
    # dense 3×3 256→64 (147456) + BN 128 + depthwise 5×5 on 64 (1600) + BN 128
    assert sum(p.numel() for p in g.parameters()) == 256 * 64 * 9 + 128 + 64 * 25 + 128
    assert g(torch.randn(1, 256, 8, 8)).shape == (1, 128, 8, 8)


def test_head_init_avoids_saturation():
    model = GRCenterNet(ModelConfig("resnet18", "none", "conv"))
    with torch.no_grad():
        hm = torch.sigmoid(model(torch.randn(2, 3, 64, 64))["hm"])
    # bias −2.19, weights std 0.001: sigmoid(−2.19) = 0.1006
    assert torch.allclose(hm, torch.full_like(hm, 0.1006), atol=0.01)


# -- torchvision naming scheme, written out independently of graspdata.train.backbones --------
def _bn(sd: dict, name: str, c: int) -> None:
    for p in ("weight", "bias", "running_mean", "running_var"):
        sd[f"{name}.{p}"] = (c,)
    sd[f"{name}.num_batches_tracked"] = ()


def torchvision_resnet_shapes(depth: int) -> dict[str, tuple]:
    blocks = {18: (2, 2, 2, 2), 34: (3, 4, 6, 3), 50: (3, 4, 6, 3)}[depth]
    basic = depth < 50
    sd: dict[str, tuple] = {"conv1.weight": (64, 3, 7, 7)}
    _bn(sd, "bn1", 64)
    cin = 64
    for li, (n, planes) in enumerate(zip(blocks, (64, 128, 256, 512), strict=True), start=1):
        cout = planes if basic else planes * 4
        for j in range(n):
            p = f"layer{li}.{j}"
            if basic:
                convs = [(planes, cin, 3, 3), (planes, planes, 3, 3)]
            else:
                convs = [(planes, cin, 1, 1), (planes, planes, 3, 3), (cout, planes, 1, 1)]
            for k, shape in enumerate(convs, start=1):
                sd[f"{p}.conv{k}.weight"] = shape
                _bn(sd, f"{p}.bn{k}", shape[0])
            if j == 0 and (li > 1 or cin != cout):
                sd[f"{p}.downsample.0.weight"] = (cout, cin, 1, 1)
                _bn(sd, f"{p}.downsample.1", cout)
            cin = cout
    sd["fc.weight"], sd["fc.bias"] = (1000, cin), (1000,)
    return sd


def torchvision_mobilenet_v2_shapes() -> dict[str, tuple]:
    sd: dict[str, tuple] = {"features.0.0.weight": (32, 3, 3, 3)}
    _bn(sd, "features.0.1", 32)
    cin, i = 32, 1
    for t, c, n in (
        (1, 16, 1),
        (6, 24, 2),
        (6, 32, 3),
        (6, 64, 4),
        (6, 96, 3),
        (6, 160, 3),
        (6, 320, 1),
    ):
        for _ in range(n):
            hid, p, j = cin * t, f"features.{i}.conv", 0
            if t != 1:
                sd[f"{p}.0.0.weight"] = (hid, cin, 1, 1)
                _bn(sd, f"{p}.0.1", hid)
                j = 1
            sd[f"{p}.{j}.0.weight"] = (hid, 1, 3, 3)
            _bn(sd, f"{p}.{j}.1", hid)
            sd[f"{p}.{j + 1}.weight"] = (c, hid, 1, 1)
            _bn(sd, f"{p}.{j + 2}", c)
            cin, i = c, i + 1
    sd[f"features.{i}.0.weight"] = (1280, 320, 1, 1)
    _bn(sd, f"features.{i}.1", 1280)
    sd["classifier.1.weight"], sd["classifier.1.bias"] = (1000, 1280), (1000,)
    return sd


def _random_state(shapes: dict[str, tuple]) -> dict:
    g = torch.Generator().manual_seed(0)
    return {
        k: torch.tensor(7) if k.endswith("num_batches_tracked") else torch.randn(s, generator=g)
        for k, s in shapes.items()
    }


@pytest.mark.parametrize(
    "name,shapes",
    [
        ("resnet18", torchvision_resnet_shapes(18)),
        ("resnet50", torchvision_resnet_shapes(50)),
        ("mobilenet_v2", torchvision_mobilenet_v2_shapes()),
    ],
)
def test_backbone_keys_are_torchvision_keys(tmp_path, name, shapes):
    bb = build_backbone(name)
    classifier = {k for k in shapes if k.startswith(("fc.", "classifier."))}
    assert {k: tuple(v.shape) for k, v in bb.state_dict().items()} == {
        k: v for k, v in shapes.items() if k not in classifier
    }
    sd = _random_state(shapes)
    path = tmp_path / f"{name}.pth"
    torch.save(sd, path)
    load_backbone_weights(bb, path)
    own = bb.state_dict()
    assert all(torch.equal(own[k], sd[k]) for k in own)


def test_backbone_weights_without_num_batches_tracked_load(tmp_path):
    shapes = {k: v for k, v in torchvision_resnet_shapes(18).items() if "num_batches" not in k}
    path = tmp_path / "old.pth"
    sd = _random_state(shapes)
    torch.save(sd, path)
    bb = build_backbone("resnet18")
    load_backbone_weights(bb, path)
    own = bb.state_dict()
    tracked = {k for k in own if k.endswith("num_batches_tracked")}
    assert len(tracked) == 20 and set(own) - set(sd) == tracked  # 20 BatchNorms in ResNet18
    assert all(torch.equal(own[k], sd[k]) for k in set(own) - tracked)  # the file's, all
    assert all(own[k].item() == 0 for k in tracked)  # the absent counters keep a fresh start


def test_mismatched_backbone_weights_rejected(tmp_path):
    path = tmp_path / "r34.pth"
    torch.save(_random_state(torchvision_resnet_shapes(34)), path)
    with pytest.raises(DataError, match=r"r34\.pth.*resnet18.*unexpected.*layer1\.2"):
        load_backbone_weights(build_backbone("resnet18"), path)
    renamed = {"module." + k: v for k, v in _random_state(torchvision_resnet_shapes(18)).items()}
    torch.save(renamed, path)
    with pytest.raises(DataError, match="missing"):
        load_backbone_weights(build_backbone("resnet18"), path)
    path.write_text("not a checkpoint")
    with pytest.raises(DataError, match="not a torch checkpoint"):
        load_backbone_weights(build_backbone("resnet18"), path)


def test_checkpoint_from_other_architecture_rejected():
    a = GRCenterNet(ModelConfig("resnet18", "none", "conv"))
    b = GRCenterNet(ModelConfig("resnet18", "eca-cbam", "gsconv"))
    with pytest.raises(DataError, match="run/best.pt: checkpoint weights do not fit"):
        load_model_state(b, a.state_dict(), "run/best.pt")
