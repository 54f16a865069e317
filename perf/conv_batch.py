"""Why the CPU budgets evaluate two envs per row: PyTorch's convolution kernel choice at batch 1.

LeRobot's ACT runs its ResNet-18 trunk once per camera. At batch 1, with one thread and 3x3 kernels,
PyTorch's ``ConvParams::use_mkldnn`` sends a convolution whose input has at most 20480 elements to
its own im2col kernel (``aten::_slow_conv2d_forward``) instead of oneDNN. On 64x64 wrist images that
is 19 of the trunk's 20 convolutions. At batch 2 every convolution goes to oneDNN. The script times
the trunk (ACT's: torchvision ResNet-18 with frozen batch norms, up to ``layer4``) at batch 1 and 2 on
one thread and counts the kernels each runs, with PyTorch's profiler::

    OMP_NUM_THREADS=1 .venv/bin/python perf/conv_batch.py
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--iters", type=int, default=50)
    args = ap.parse_args()

    import torch
    import torchvision
    from torch.profiler import profile
    from torchvision.models._utils import IntermediateLayerGetter
    from torchvision.ops.misc import FrozenBatchNorm2d

    torch.set_num_threads(1)
    backbone = torchvision.models.resnet18(weights=None, norm_layer=FrozenBatchNorm2d)
    trunk = IntermediateLayerGetter(backbone, return_layers={"layer4": "feature_map"}).eval()

    def cpu_ms(x) -> float:
        with torch.inference_mode():
            for _ in range(5):
                trunk(x)
            t = time.process_time()
            for _ in range(args.iters):
                trunk(x)
        return (time.process_time() - t) / args.iters * 1e3

    def kernels(x) -> dict[str, int]:
        with torch.inference_mode(), profile() as prof:
            trunk(x)
        names = ("aten::_slow_conv2d_forward", "aten::mkldnn_convolution")
        return {n: sum(e.count for e in prof.key_averages() if e.key == n) for n in names}

    print("| image | batch | CPU ms per call | CPU ms per image | im2col convolutions | oneDNN convolutions |")
    print("|---|---:|---:|---:|---:|---:|")
    for size in args.sizes:
        for batch in (1, 2):
            x = torch.randn(batch, 3, size, size)
            ms, k = cpu_ms(x), kernels(x)
            print(f"| {size}x{size} | {batch} | {ms:.1f} | {ms / batch:.1f} | {k['aten::_slow_conv2d_forward']} "
                  f"| {k['aten::mkldnn_convolution']} |")
    print(f"\ntorch {torch.__version__}, one thread")


if __name__ == "__main__":
    main()
