"""Training-step time and closed-loop latency of G-CompACT against LeRobot's ACT, same shapes, same run.

    python perf/policy_speed.py [--train-steps 5] [--infer-steps 30] [--threads 2]

Shapes (the issue's): two 128x128 cameras, 12-d state, 12-d action, chunk 60, training batch 8,
ACT's default transformer (dim 512, 4+1 layers, CVAE), ResNet-18 trunk (random init: no download).
G-CompACT adds FiLM on the trunk's feature map and a text embedding per sample (cached; the
hashed fallback is used here, which costs the same as a cache hit on CLIP embeddings).

Measured, each as the median over the timed repetitions, policies interleaved to share load drift:

* training step: forward + backward + optimizer step (``policy.train()``), batch 8, each policy with
  the optimizer its config presets (ACT: ``adamw``; G-CompACT: ``adamw_fused``), and two ablations:
  G-CompACT with ``onednn_matmuls=false`` (PyTorch's MKL products), and "G-CompACT on ACT's paths"
  (per-camera trunk calls, ``adamw``, PyTorch's products) to show what the three speed paths give;
* ACT chunk prediction: ``predict_action_chunk`` at batch 1 (ACT's default chunked execution);
* G-CompACT closed-loop step: ``select_action`` with temporal ensembling (a prediction every step),
  batch 1, under ``torch.inference_mode`` — plain, with the inference-only speed-ups of
  ``GCompactPolicy.optimize_for_inference()`` (batch norms folded into convolutions, channels-last),
  and additionally under ``torch.autocast("cpu", dtype=torch.bfloat16)`` (pays off on CPUs with
  AVX512-BF16/AMX; the printed action difference shows its cost in accuracy), and with
  ``inference_backend="onnxruntime"`` (the network run by ONNX Runtime, ``onnx_runtime.py``) and
  ``"onnxruntime_int8"`` (the same graph, matmuls dynamically quantized to int8);
* the ResNet-18 trunk alone on the two cameras, to show where the time goes;
* with ``--amp``, both training steps again under bf16 autocast, on fresh copies of the two policies:
  what ``lerobot-train --policy.use_amp=true`` runs on a CPU (Accelerate's ``mixed_precision="bf16"``).
  It pays off only on CPUs with native BF16 (``grep -o avx512_bf16 /proc/cpuinfo``).

Prints a Markdown table; ratios are G-CompACT / ACT from this run.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import torch

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.policies.act.modeling_act import ACTPolicy

from lerobot_equicontact.datasets import schema
from lerobot_equicontact.policies.gcompact.configuration_gcompact import GCompactConfig
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy

CAMS = [schema.image_key(c) for c in schema.WRIST_CAMERAS]


def features(image_size: int) -> tuple[dict, dict]:
    inputs = {schema.STATE: PolicyFeature(FeatureType.STATE, (12,))}
    inputs.update({k: PolicyFeature(FeatureType.VISUAL, (3, image_size, image_size)) for k in CAMS})
    return inputs, {schema.ACTION: PolicyFeature(FeatureType.ACTION, (12,))}


def make_policies(image_size: int, chunk: int, gcompact_options: dict | None = None,
                  **sizes) -> tuple[ACTPolicy, GCompactPolicy]:
    """ACT and G-CompACT with the same shapes (``gcompact_options``: G-CompACT config overrides)."""
    inputs, outputs = features(image_size)
    common = dict(input_features=inputs, output_features=outputs, device="cpu", pretrained_backbone_weights=None,
                  chunk_size=chunk, **sizes)
    torch.manual_seed(0)
    act = ACTPolicy(ACTConfig(n_action_steps=chunk, **common))
    gc = GCompactPolicy(GCompactConfig(text_encoder=None, reference_noise=False, n_action_steps=1,
                                       temporal_ensemble_coeff=0.01, **common, **(gcompact_options or {})))
    return act, gc


def batch(batch_size: int, image_size: int, chunk: int, with_action: bool) -> dict:
    b = {schema.STATE: torch.randn(batch_size, 12)}
    b.update({k: torch.rand(batch_size, 3, image_size, image_size) for k in CAMS})
    if with_action:
        b[schema.ACTION] = torch.randn(batch_size, chunk, 12)
        b["action_is_pad"] = torch.zeros(batch_size, chunk, dtype=torch.bool)
        b["task"] = [f"task {i % 3}" for i in range(batch_size)]
    return b


def timed(fn) -> tuple[float, float]:
    """(wall-clock seconds, process CPU seconds) of one call. On a shared machine the CPU time of a
    single-threaded run is the better estimate of the unloaded latency (waiting is not counted)."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def train_step_fn(policy, optimizer, data, amp: bool = False):
    """One training step; ``amp``: the forward under bf16 autocast, as ``lerobot-train --policy.use_amp=true``
    runs it on a CPU (Accelerate's ``mixed_precision="bf16"``: ``torch.autocast("cpu", torch.bfloat16)``)."""
    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=amp):
            loss, _ = policy.forward(data)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--train-steps", type=int, default=3)
    parser.add_argument("--infer-steps", type=int, default=15)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--chunk", type=int, default=60)
    parser.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", 2)))
    parser.add_argument("--dim-model", type=int, default=512, help="ACT default 512")
    parser.add_argument("--dim-feedforward", type=int, default=3200, help="ACT default 3200")
    parser.add_argument("--n-encoder-layers", type=int, default=4, help="ACT default 4")
    parser.add_argument("--skip-train", action="store_true", help="time inference only")
    parser.add_argument("--amp", action="store_true", help="also time both training steps under bf16 autocast "
                        "(lerobot-train --policy.use_amp=true on a CPU)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    sizes = dict(dim_model=args.dim_model, dim_feedforward=args.dim_feedforward, n_encoder_layers=args.n_encoder_layers)

    act, gc = make_policies(args.image_size, args.chunk, **sizes)
    gc_act_paths = make_policies(args.image_size, args.chunk, dict(onednn_matmuls=False), **sizes)[1]
    gc_act_paths.model.batch_cameras = False
    gc_torch_matmuls = make_policies(args.image_size, args.chunk, dict(onednn_matmuls=False), **sizes)[1]
    train_data = batch(args.batch_size, args.image_size, args.chunk, with_action=True)
    policies = {"act": act, "gcompact": gc, "gcompact on ACT's paths": gc_act_paths,
                "gcompact, torch matmuls": gc_torch_matmuls}
    if args.amp:  # separate copies: the timed steps change the weights
        policies["act (amp)"], policies["gcompact (amp)"] = make_policies(args.image_size, args.chunk, **sizes)
    steps = {}
    for name, policy in policies.items():
        policy.train()
        preset = policy.config.get_optimizer_preset()
        if name == "gcompact on ACT's paths":
            preset = ACTConfig.get_optimizer_preset(policy.config)
        optimizer = preset.build(policy.get_optim_params())
        steps[name] = train_step_fn(policy, optimizer, train_data, amp=name.endswith("(amp)"))
        if not args.skip_train:
            steps[name]()  # warm-up
    nan = (float("nan"), float("nan"))
    train = {name: [] if not args.skip_train else [nan] for name in policies}
    for i in range(0 if args.skip_train else args.train_steps):
        for name in policies:
            train[name].append(timed(steps[name]))
            print(f"  train step {i} {name}: {train[name][-1][0] * 1e3:.0f} ms", flush=True)

    obs = batch(1, args.image_size, args.chunk, with_action=False)
    act.eval(), gc.eval()
    gc_fast = make_policies(args.image_size, args.chunk, **sizes)[1]
    gc_fast.load_state_dict(gc.state_dict())
    gc_fast.eval()
    gc_fast.optimize_for_inference()
    gc_ort = make_policies(args.image_size, args.chunk, **sizes)[1]
    gc_ort.load_state_dict(gc.state_dict())
    gc_ort.eval()
    gc_ort.config.inference_backend = "onnxruntime"
    gc_int8 = make_policies(args.image_size, args.chunk, **sizes)[1]
    gc_int8.load_state_dict(gc.state_dict())
    gc_int8.eval()
    gc_int8.config.inference_backend = "onnxruntime_int8"
    infer = {"act chunk": [], "gcompact step": [], "gcompact step (optimized)": [],
             "gcompact step (optimized, bf16)": [], "gcompact step (onnxruntime)": [], "gcompact step (onnxruntime_int8)": [],
             "trunk, 2 cameras": []}

    def bf16_step():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return gc_fast.select_action(obs)

    with torch.inference_mode():
        calls = {
            "act chunk": lambda: act.predict_action_chunk(obs),
            "gcompact step": lambda: gc.select_action(obs),
            "gcompact step (optimized)": lambda: gc_fast.select_action(obs),
            "gcompact step (optimized, bf16)": bf16_step,
            "gcompact step (onnxruntime)": lambda: gc_ort.select_action(obs),
            "gcompact step (onnxruntime_int8)": lambda: gc_int8.select_action(obs),
            "trunk, 2 cameras": lambda: [gc.model.backbone.trunk(obs[k]) for k in CAMS],
        }
        gc.reset(), gc_fast.reset(), gc_ort.reset(), gc_int8.reset()
        for fn in calls.values():
            fn(), fn()  # warm-up
        for _ in range(args.infer_steps):
            for name, fn in calls.items():
                infer[name].append(timed(fn))
        # the optimisation is exact up to float rounding
        gc.reset(), gc_fast.reset()
        reference = gc.predict_action_chunk(obs)
        max_diff = (reference - gc_fast.predict_action_chunk(obs)).abs().max().item()
        ort_diff = (reference - gc_ort.predict_action_chunk(obs)).abs().max().item()
        int8_diff = (reference - gc_int8.predict_action_chunk(obs)).abs().max().item()
        with torch.autocast("cpu", dtype=torch.bfloat16):
            bf16_diff = (reference - gc_fast.predict_action_chunk(obs).float()).abs().max().item()

    wall = {k: statistics.median(w for w, _ in v) for k, v in {**train, **infer}.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in {**train, **infer}.items()}
    print(f"torch {torch.__version__}, {args.threads} threads, {platform.processor() or platform.machine()}, "
          f"load average {os.getloadavg()[0]:.1f}, batch {args.batch_size}, images 2x{args.image_size}^2, chunk "
          f"{args.chunk}, dim_model {args.dim_model}, dim_feedforward {args.dim_feedforward}, "
          f"encoder layers {args.n_encoder_layers}; medians of {args.train_steps} training / {args.infer_steps} "
          "inference repetitions")
    print("\n| measurement | ACT wall | G-CompACT wall | ratio | ACT CPU | G-CompACT CPU | ratio |")
    print("|---|---:|---:|---:|---:|---:|---:|")

    def row(label: str, act_key: str | None, gc_key: str) -> None:
        cells = []
        for table in (wall, cpu):
            a, g = (table[act_key] if act_key else None), table[gc_key]
            cells += [f"{a * 1e3:.1f} ms" if a else "", f"{g * 1e3:.1f} ms", f"{g / a:.2f}x" if a else ""]
        print(f"| {label} | " + " | ".join(cells) + " |")

    row(f"training step (batch {args.batch_size})", "act", "gcompact")
    row("training step, G-CompACT without oneDNN matmuls (onednn_matmuls=false)", "act", "gcompact, torch matmuls")
    row("training step, G-CompACT on ACT's paths (per-camera trunk, adamw, torch matmuls)", "act",
        "gcompact on ACT's paths")
    if args.amp:
        row("training step, both under bf16 autocast (use_amp)", "act (amp)", "gcompact (amp)")
        row("training step, G-CompACT under bf16 autocast vs ACT in fp32", "act", "gcompact (amp)")
    row("prediction at batch 1 (ACT: a chunk; G-CompACT: select_action with ensembling)", "act chunk", "gcompact step")
    row("G-CompACT step after optimize_for_inference()", "act chunk", "gcompact step (optimized)")
    row("G-CompACT step, optimize_for_inference() + bf16 autocast", "act chunk", "gcompact step (optimized, bf16)")
    row("G-CompACT step, inference_backend=onnxruntime", "act chunk", "gcompact step (onnxruntime)")
    row("G-CompACT step, inference_backend=onnxruntime_int8", "act chunk", "gcompact step (onnxruntime_int8)")
    row("of which: ResNet-18 trunk on the 2 cameras (plain fp32)", None, "trunk, 2 cameras")
    if not args.skip_train:
        ratio = {k: wall["act"] / wall[k] for k in ("gcompact", "gcompact, torch matmuls", "gcompact on ACT's paths")}
        print(f"\ntraining samples/s vs ACT (wall): G-CompACT {ratio['gcompact']:.2f}x, without oneDNN matmuls "
              f"{ratio['gcompact, torch matmuls']:.2f}x, on ACT's paths {ratio["gcompact on ACT's paths"]:.2f}x")
        if args.amp:
            print(f"under bf16 autocast: G-CompACT {wall['act (amp)'] / wall['gcompact (amp)']:.2f}x ACT's (amp), "
                  f"{wall['act'] / wall['gcompact (amp)']:.2f}x ACT's in fp32; ACT amp / fp32 "
                  f"{wall['act'] / wall['act (amp)']:.2f}x")
    print(f"\nmax |action difference| vs plain (normalized units): optimized {max_diff:.2e}, "
          f"optimized + bf16 {bf16_diff:.2e}, onnxruntime {ort_diff:.2e}, onnxruntime_int8 {int8_diff:.2e}")


if __name__ == "__main__":
    main()
