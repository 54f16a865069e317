"""The work of a training step at the paper's sizes against the rates it runs at: the floating-point
work of one forward + backward of ACT and of G-CompACT (``torch.utils.flop_counter``, per part), the
measured step times, and the fp32 matrix-multiply rate of one core in torch (MKL), numpy (OpenBLAS)
and oneDNN, all in one run.

    OMP_NUM_THREADS=1 .venv/bin/python perf/train_flops.py [--steps 3] [--gemm 1024]

Shapes as ``perf/policy_speed.py`` (batch 8, two 128x128 cameras, 12-d state and action, chunk 60,
dim 512, FFN 3200, 4 encoder layers, 4 CVAE encoder layers, 1 decoder layer, ResNet-18). Each policy
trains with its config's optimizer preset (ACT: ``adamw``; G-CompACT: ``adamw_fused``); G-CompACT runs
twice, with its default ``onednn_matmuls`` and with ``onednn_matmuls=false`` (PyTorch's products).

Issue #17 asks for 1.5x ACT's training samples/s on the same data and shapes. The script prints what
that needs: G-CompACT's work divided by two thirds of ACT's measured step, against the rate ACT reaches
and the core's best SGEMM rate. It also measures the one piece of a step's work that no output uses:
ACT reads only the class token of its CVAE encoder, so the last CVAE layer's other 61 rows (their
FFN, output projection and queries) could be skipped exactly. The probe times that layer both ways,
forward + backward, in PyTorch's kernels. Run the script on an otherwise idle core.
"""

from __future__ import annotations

import argparse
import platform
import time

import torch
from torch.utils.flop_counter import FlopCounterMode

from policy_speed import batch, make_policies, train_step_fn
from step_flops import GEMM_LIBRARIES, gemm_throughput
from train_profile import median_ms

PARTS = {  # module path inside ``policy.model`` -> label
    "backbone": "vision trunk (both cameras)",
    "vae_encoder": "CVAE encoder (4 layers, 62 tokens)",
    "encoder": "transformer encoder",
    "decoder": "transformer decoder",
}


def step_flops(policy, data) -> dict[str, int]:
    """FLOPs of one forward + backward, in total and per ``PARTS`` (FlopCounterMode attributes the
    backward of a module to it)."""
    with FlopCounterMode(display=False, depth=None) as counter:
        loss, _ = policy.forward(data)
        loss.backward()
    per_module = counter.get_flop_counts()
    prefix = type(policy.model).__name__ + "."  # FlopCounterMode names modules from the root it sees
    out = {"total": int(counter.get_total_flops())}
    for part in PARTS:
        out[part] = int(sum(per_module.get(prefix + part, {}).values()))
    policy.zero_grad(set_to_none=True)
    return out


def last_layer_probe(policy, data, n: int) -> dict[str, float]:
    """The CVAE encoder's last layer, forward + backward of the class token's output, computed over
    all 62 rows (as ACT does) and for the class row only (queries, output projection and FFN of one
    row; keys and values of all). Returns seconds, FLOPs and the largest output difference."""
    layer = policy.model.vae_encoder.layers[-1]
    assert not layer.pre_norm, "the class-row path below is written for ACT's default post-norm layer"
    layer.eval()  # no dropout: the two paths must agree
    tokens, dim = data["action"].shape[1] + 2, policy.config.dim_model
    x = torch.randn(tokens, data["action"].shape[0], dim, requires_grad=True)
    pos = torch.randn(tokens, 1, dim)
    mask = torch.zeros(data["action"].shape[0], tokens, dtype=torch.bool)

    def full():
        return layer(x, pos_embed=pos, key_padding_mask=mask)[0]

    def class_row():
        skip, h = x[:1], x
        k = h + pos
        a = layer.self_attn(k[:1], k, value=h, key_padding_mask=mask)[0]
        y = layer.norm1(skip + a)
        y = layer.norm2(y + layer.linear2(layer.activation(layer.linear1(y))))
        return y[0]

    with torch.no_grad():
        out = {"max difference": float((full() - class_row()).abs().max())}
    for name, fn in (("all rows", full), ("class row", class_row)):
        def fwd_bwd(fn=fn):
            fn().sum().backward()
            x.grad = None
        with FlopCounterMode(display=False) as counter:
            fwd_bwd()
        out[name + " flops"] = counter.get_total_flops()
        out[name + " s"] = median_ms(fwd_bwd, n, clock=time.process_time) / 1e3
    layer.zero_grad(set_to_none=True)
    layer.train()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=3, help="timed training steps per policy (median)")
    ap.add_argument("--gemm", type=int, default=1024, help="SGEMM side for the throughput measurement")
    args = ap.parse_args()
    torch.set_num_threads(1)
    size, chunk = 128, 60
    act, gc = make_policies(size, chunk)
    gc_torch = make_policies(size, chunk, dict(onednn_matmuls=False))[1]
    data = batch(8, size, chunk, with_action=True)
    flops, seconds = {}, {}
    for name, policy in (("ACT", act), ("G-CompACT, onednn_matmuls=false", gc_torch), ("G-CompACT", gc)):
        policy.train()
        # FlopCounterMode does not see oneDNN's operator: the default G-CompACT does the same
        # products as with onednn_matmuls=false, so it is given that count.
        flops[name] = flops["G-CompACT, onednn_matmuls=false"] if name == "G-CompACT" else step_flops(policy, data)
        optimizer = policy.config.get_optimizer_preset().build(policy.get_optim_params())
        seconds[name] = median_ms(train_step_fn(policy, optimizer, data), args.steps, clock=time.process_time) / 1e3
    probe = last_layer_probe(gc_torch, data, 5)
    rates = {lib: gemm_throughput(args.gemm, library=lib) for lib in GEMM_LIBRARIES}
    peak = max(rates.values())
    print(f"machine: {platform.processor() or platform.machine()}, torch {torch.__version__}, 1 thread, "
          f"batch 8, two {size}x{size} cameras, chunk {chunk}\n")
    # Per part for G-CompACT only: ACT calls its trunk once per camera, and FlopCounterMode then
    # attributes part of the later modules' backward to the trunk (ACT's parts sum to more than its total).
    print("| part of forward + backward | G-CompACT GFLOP |\n|---|---:|")
    for part, label in PARTS.items():
        print(f"| {label} | {flops['G-CompACT'][part] / 1e9:.1f} |")
    print(f"| **total** (ACT: {flops['ACT']['total'] / 1e9:.1f}) | **{flops['G-CompACT']['total'] / 1e9:.1f}** |\n")
    print("(counted with onednn_matmuls=false; the default does the same products through oneDNN)\n")
    print("| policy | training step CPU (median) | GFLOP/s reached | of the SGEMM rate |\n|---|---:|---:|---:|")
    for name in flops:
        rate = flops[name]["total"] / seconds[name]
        print(f"| {name} | {1000 * seconds[name]:.0f} ms | {rate / 1e9:.1f} | {rate / peak:.0%} |")
    target = seconds["ACT"] / 1.5
    need = flops["G-CompACT"]["total"] / target
    print("\nsingle-thread SGEMM " + f"{args.gemm}x{args.gemm}, GFLOP/s: "
          + ", ".join(f"{lib} {r / 1e9:.1f}" for lib, r in rates.items()) + "; 'the SGEMM rate' is the best of them")
    print(f"G-CompACT / ACT samples/s: {seconds['ACT'] / seconds['G-CompACT']:.2f}x "
          f"(onednn_matmuls=false: {seconds['ACT'] / seconds['G-CompACT, onednn_matmuls=false']:.2f}x)")
    print(f"1.5x ACT needs a G-CompACT step <= {1000 * target:.0f} ms: {need / 1e9:.1f} GFLOP/s, "
          f"{need / (flops['ACT']['total'] / seconds['ACT']):.2f}x the rate ACT reaches, "
          f"{need / peak:.2f}x this core's SGEMM rate")
    saved_s = probe["all rows s"] - probe["class row s"]
    saved_f = probe["all rows flops"] - probe["class row flops"]
    print(f"\nexact cut left: the last CVAE layer for the class row only (max difference "
          f"{probe['max difference']:.1e}): {1000 * probe['all rows s']:.0f} -> {1000 * probe['class row s']:.0f} ms, "
          f"{saved_f / 1e9:.1f} GFLOP saved ({saved_f / flops['G-CompACT']['total']:.1%} of the step's work); "
          f"with it G-CompACT with PyTorch's products would reach "
          f"{seconds['ACT'] / (seconds['G-CompACT, onednn_matmuls=false'] - saved_s):.2f}x ACT")


if __name__ == "__main__":
    main()
