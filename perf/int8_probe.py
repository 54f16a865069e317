"""Probe: would int8 quantization make G-CompACT's closed-loop step real-time on one CPU core?

    OMP_NUM_THREADS=1 python perf/int8_probe.py [--calibration 16] [--repeats 15]

The paper-size network (dim 512, FFN 3200, 4 encoder layers, chunk 60, two 128x128 cameras,
ResNet-18, random init) is exported with the backend's own ``export_onnx`` and run by ONNX Runtime
on one thread: fp32 (what ``--policy.inference_backend=onnxruntime`` runs), dynamic int8 of the
matmuls (``onnxruntime_int8``), dynamic int8 of convolutions and matmuls, and static int8 (QDQ, per-channel weights, MinMax calibration on ``--calibration``
random observations) of the convolutions alone and of convolutions + matmuls. LeRobot's ACT chunk
prediction (PyTorch) at the same shapes is the baseline of the same run. Reports single-thread
CPU time (median) and the max action difference from PyTorch in normalised units: an int8 backend
would need a success-rate check on a trained policy (the issue's rule), fp32 needs none.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from policy_speed import CAMS, batch, make_policies  # noqa: E402

from lerobot_equicontact.policies.gcompact.onnx_runtime import InferenceGraph, export_onnx  # noqa: E402


def cpu_ms(fn, repeats: int) -> float:
    fn(), fn()
    times = []
    for _ in range(repeats):
        c = time.process_time()
        fn()
        times.append(time.process_time() - c)
    return statistics.median(times) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calibration", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    torch.set_num_threads(1)
    import onnxruntime as ort
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_dynamic, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    act, gc = make_policies(128, 60, dim_model=512, dim_feedforward=3200, n_encoder_layers=4)
    act.eval(), gc.eval()
    obs = batch(1, 128, 60, with_action=False)
    names = ["state", "image_0", "image_1"]
    feeds = {"state": obs["observation.state"].numpy(), **{f"image_{i}": obs[k].numpy() for i, k in enumerate(CAMS)}}
    graph = InferenceGraph(gc.model, gc.inference_text_embedding()).eval()
    with torch.no_grad():
        reference = graph(obs["observation.state"], *[obs[k] for k in CAMS]).numpy()

    def session(path: str):
        so = ort.SessionOptions()
        so.intra_op_num_threads, so.inter_op_num_threads = 1, 1
        so.log_severity_level = 3
        return ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])

    class Calibration(CalibrationDataReader):
        def __init__(self):
            samples = [batch(1, 128, 60, with_action=False) for _ in range(args.calibration)]
            self.it = iter([{"state": s["observation.state"].numpy(),
                             **{f"image_{i}": s[k].numpy() for i, k in enumerate(CAMS)}} for s in samples])

        def get_next(self):
            return next(self.it, None)

    with tempfile.TemporaryDirectory() as tmp:
        fp32 = os.path.join(tmp, "fp32.onnx")
        with open(fp32, "wb") as f:
            f.write(export_onnx(graph, obs["observation.state"], [obs[k] for k in CAMS]))
        pre = os.path.join(tmp, "pre.onnx")
        quant_pre_process(fp32, pre)
        variants = {"fp32 (the onnxruntime backend)": fp32}
        variants["dynamic int8, matmuls"] = os.path.join(tmp, "dyn.onnx")
        quantize_dynamic(pre, variants["dynamic int8, matmuls"], weight_type=QuantType.QInt8,
                         op_types_to_quantize=["MatMul", "Gemm"])
        variants["dynamic int8, convolutions + matmuls"] = os.path.join(tmp, "dyn_conv.onnx")
        quantize_dynamic(pre, variants["dynamic int8, convolutions + matmuls"], weight_type=QuantType.QUInt8,
                         op_types_to_quantize=["Conv", "MatMul", "Gemm"])
        for label, ops in (("static int8, convolutions", ["Conv"]),
                           ("static int8, convolutions + matmuls", ["Conv", "MatMul", "Gemm"])):
            variants[label] = os.path.join(tmp, f"{len(ops)}.onnx")
            quantize_static(pre, variants[label], Calibration(), quant_format=QuantFormat.QDQ, per_channel=True,
                            activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8, reduce_range=True,
                            op_types_to_quantize=ops)
        with torch.inference_mode():
            act_ms = cpu_ms(lambda: act.predict_action_chunk(obs), args.repeats)
        print(f"torch {torch.__version__}, onnxruntime {ort.__version__}, 1 thread, load average "
              f"{os.getloadavg()[0]:.1f}; medians of {args.repeats}\n")
        print("| network | CPU ms | vs ACT's chunk | max action difference |")
        print("|---|---:|---:|---:|")
        print(f"| ACT chunk prediction (PyTorch) | {act_ms:.1f} | 1.00x | |")
        for label, path in variants.items():
            s = session(path)
            out = s.run(None, feeds)[0]
            ms = cpu_ms(lambda: s.run(None, feeds), args.repeats)
            print(f"| G-CompACT, {label} | {ms:.1f} | {ms / act_ms:.2f}x | {np.abs(out - reference).max():.1e} |",
                  flush=True)


if __name__ == "__main__":
    main()
