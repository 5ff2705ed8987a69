"""Parameters, FLOPs and latency of G-RCenterNet: every Table 1 variant × every backbone.

FLOPs are counted here with forward hooks (no extra dependency) over Conv1d/Conv2d,
ConvTranspose2d and Linear layers: MACs = output elements × (C_in / groups) × kernel size for a
convolution, input elements × (C_out / groups) × kernel size for a transposed one, in × out for
a linear layer; FLOPs = 2 × MACs. BatchNorm, activations, pooling and the attention's
element-wise products are left out (a few % at most). Shapes come from a forward on torch's
"meta" device (no arithmetic), so counting is instant.

CPU latency: batch 1, 512×512, eval mode, inference_mode, the minimum of --runs after a
warm-up (other processes on a shared machine only ever add time). GPU
FPS (fp32 and AMP, batch 1) of the paper configuration only where CUDA is available.

    python bench/bench_model.py [--runs 3] [--latency table1|all|none] [--size 512]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import torch
from torch import nn

from graspdata.train.model import GRCenterNet, ModelConfig

VARIANTS = [  # Table 1 of the paper: (name, attention, decoder)
    ("plain", "none", "conv"),
    ("+CBAM", "cbam", "conv"),
    ("+ECA-CBAM", "eca-cbam", "conv"),
    ("+GSConv", "none", "gsconv"),
    ("both", "eca-cbam", "gsconv"),
]
BACKBONES = ["resnet18", "resnet34", "resnet50", "resnet101", "mobilenet_v2"]


def count_macs(module: nn.Module, x: torch.Tensor) -> dict[str, int]:
    """MACs per top-level part of the model (backbone, att_stem, att_out, decoder, heads)."""
    per: dict[str, int] = {}
    hooks = []

    def hook(name):
        def f(m, inputs, out):
            inp = inputs[0]
            if isinstance(m, nn.ConvTranspose2d):
                k = m.kernel_size[0] * m.kernel_size[1]
                macs = inp[0].numel() * (m.out_channels // m.groups) * k
            elif isinstance(m, (nn.Conv1d, nn.Conv2d)):
                k = 1
                for s in m.kernel_size:
                    k *= s
                macs = out[0].numel() * (m.in_channels // m.groups) * k
            else:  # Linear
                macs = m.in_features * m.out_features * (inp.numel() // inp.shape[-1] // len(inp))
            per[name] = per.get(name, 0) + macs

        return f

    for name, m in module.named_modules():
        if isinstance(m, (nn.Conv1d, nn.Conv2d, nn.ConvTranspose2d, nn.Linear)):
            hooks.append(m.register_forward_hook(hook(name.split(".")[0])))
    with torch.no_grad():
        module(x)
    for h in hooks:
        h.remove()
    return per


def params(m: nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def latency(fn, x: torch.Tensor, runs: int, warmup: int = 1) -> float:
    with torch.inference_mode():
        for _ in range(warmup):
            fn(x)
        ts = []
        for _ in range(runs):
            t = time.perf_counter()
            fn(x)
            ts.append(time.perf_counter() - t)
    return min(ts)  # on a shared machine the minimum is the least disturbed figure


def decoder_times(channels: int, side: int, runs: int) -> list[tuple[float, float]]:
    """(min, median) ms of the conv and the gsconv decoder on one (1, C, side, side) map."""
    from graspdata.train.decoder import Decoder

    decs = [Decoder(channels, k).eval() for k in ("conv", "gsconv")]
    x = torch.randn(1, channels, side, side)
    times: list[list[float]] = [[], []]
    with torch.inference_mode():
        for d in decs:
            d(x)
        for _ in range(runs):
            for i, d in enumerate(decs):
                t = time.perf_counter()
                d(x)
                times[i].append(1000 * (time.perf_counter() - t))
    return [(min(t), statistics.median(t)) for t in times]


def gpu_fps(cfg: ModelConfig, size: int, runs: int = 100) -> tuple[float, float]:
    model = GRCenterNet(cfg).cuda().eval().to(memory_format=torch.channels_last)
    x = torch.randn(1, 3, size, size, device="cuda").contiguous(memory_format=torch.channels_last)
    out = []
    for amp in (False, True):
        with torch.inference_mode(), torch.autocast("cuda", enabled=amp):
            for _ in range(10):
                model(x)
            torch.cuda.synchronize()
            t = time.perf_counter()
            for _ in range(runs):
                model(x)
            torch.cuda.synchronize()
        out.append(runs / (time.perf_counter() - t))
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument(
        "--latency",
        choices=["table1", "all", "none"],
        default="table1",
        help="table1: latency of the 5 variants on ResNet50 and of every backbone "
        "in the paper's configuration; all: the whole grid",
    )
    ap.add_argument("--decoder-runs", type=int, default=30)
    ap.add_argument("--threads", type=int, default=None)
    a = ap.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    print(
        f"# {os.cpu_count()} CPUs, torch {torch.__version__}, {torch.get_num_threads()} "
        f"threads, load average {os.getloadavg()[0]:.2f} at start; input {a.size}×{a.size}"
    )
    print("# FLOPs counted with forward hooks, = 2 × MACs; CPU ms: batch 1, min of --runs")
    x_meta = torch.empty(1, 3, a.size, a.size, device="meta")
    x = torch.randn(1, 3, a.size, a.size)
    hdr = (
        f"{'backbone':13s} {'variant':10s} {'params M':>8s} {'GFLOPs':>7s} {'dec GFLOPs':>10s} "
        f"{'dec params M':>12s} {'CPU ms':>8s} {'dec CPU ms':>10s}"
    )
    print(hdr)
    print("-" * len(hdr))
    dec_rows = {}
    for bb in BACKBONES:
        for name, att, dec in VARIANTS:
            cfg = ModelConfig(bb, att, dec, "theta")
            with torch.device("meta"):
                meta = GRCenterNet(cfg)
            macs = count_macs(meta, x_meta)
            total = sum(macs.values())
            model = None
            timed = a.latency == "all" or (
                a.latency == "table1" and (bb == "resnet50" or (att, dec) == ("eca-cbam", "gsconv"))
            )
            ms = dec_ms = float("nan")
            if timed:
                model = GRCenterNet(cfg).eval()
                ms = 1000 * latency(model, x, a.runs)
                with torch.inference_mode():
                    feat = model.att_out(
                        model.backbone.body(model.att_stem(model.backbone.stem(x)))
                    )
                dec_ms = 1000 * latency(model.decoder, feat, max(a.runs, 5))
            dec_rows[(bb, dec)] = (macs["decoder"], params(meta.decoder), dec_ms)
            print(
                f"{bb:13s} {name:10s} {params(meta) / 1e6:8.2f} {2 * total / 1e9:7.2f} "
                f"{2 * macs['decoder'] / 1e9:10.3f} {params(meta.decoder) / 1e6:12.3f} "
                f"{ms:8.1f} {dec_ms:10.1f}",
                flush=True,
            )
    print()
    print(
        "# decoder alone, gsconv against conv (same input map; CPU: min and median of "
        f"{a.decoder_runs} interleaved runs each, the two decoders alternating)"
    )
    timed_dec = {}
    for bb in BACKBONES:
        (mc, pc, _), (mg, pg, _) = dec_rows[(bb, "conv")], dec_rows[(bb, "gsconv")]
        c = GRCenterNet(ModelConfig(bb, "none", "conv")).backbone.out_channels
        if c not in timed_dec:
            timed_dec[c] = decoder_times(c, a.size // 32, a.decoder_runs)
        (c_min, c_med), (g_min, g_med) = timed_dec[c]
        print(
            f"{bb:13s} FLOPs {2 * mc / 1e9:.3f} → {2 * mg / 1e9:.3f} G ({100 * (1 - mg / mc):.0f}"
            f" % less), params {pc / 1e6:.3f} → {pg / 1e6:.3f} M "
            f"({100 * (1 - pg / pc):.0f} % less), CPU {c_min:.1f} → {g_min:.1f} ms min, "
            f"{c_med:.1f} → {g_med:.1f} ms median ({c} input channels)"
        )
    if torch.cuda.is_available():
        fp32, amp = gpu_fps(ModelConfig("resnet50", "eca-cbam", "gsconv", "theta"), a.size)
        print(
            f"\n# GPU {torch.cuda.get_device_name()}: paper configuration, batch 1: "
            f"{fp32:.1f} FPS fp32, {amp:.1f} FPS AMP (paper: 53 FPS on an RTX 2080 Ti)"
        )
    else:
        print("\n# no CUDA device here: GPU FPS not measured")
    print(f"# load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
