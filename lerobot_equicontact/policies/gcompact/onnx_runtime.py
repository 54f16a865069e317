"""G-CompACT's chunk prediction run by ONNX Runtime (``--policy.inference_backend=onnxruntime``).

At the first prediction the eval-mode network is traced once into an ONNX graph
``(state, image_0, ..., image_{n-1}) -> chunk`` with a dynamic batch dimension: the prompt-set text
embedding and its FiLM modulation become constants of the graph, the CVAE latent is ACT's zero
vector at inference. The graph is kept in memory (no file) and run by ONNX Runtime's CPU
execution provider with as many intra-op threads as torch uses (``torch.get_num_threads()``).
ONNX Runtime fuses the convolutions with their folded batch norms and activations and the
attention's matmuls, which at the paper's sizes takes about half the CPU time of PyTorch's eager
forward for the same actions (``perf/policy_speed.py``; tested to 1e-4).

``--policy.inference_backend=onnxruntime_int8`` quantizes that graph's matrix products (``MatMul``,
``Gemm``: the transformer's and the heads' linear maps) to int8 with ONNX Runtime's own dynamic
quantizer: int8 weights per tensor, activations quantized at run time, so it needs no calibration
data. The convolutions stay fp32. On trained policies the actions move by about 1e-2 normalised
units on average and up to 0.1-0.4 at the worst frame (``perf/int8_action_diff.py``), so it is checked
by success rate instead (``perf/int8_success_probe.sh``); on CPUs with int8 dot-product instructions
(AVX512-VNNI, AVX-VNNI) the step costs about 0.7x the fp32 graph's at the paper's sizes
(``perf/policy_speed.py``, docs/benchmarks.md).

The session is dropped whenever the weights may change (``policy.train()``, ``load_state_dict``)
and rebuilt at the next prediction. Training never uses it.
"""

from __future__ import annotations

import io
import logging
import os
import tempfile
import warnings

import torch
from torch import Tensor, nn

from lerobot.utils.constants import OBS_IMAGES, OBS_STATE

from lerobot_equicontact.errors import UserError

INSTALL_HINT = "pip install 'lerobot_policy_equicontact[fast]'  (onnxruntime and onnx)"


class InferenceGraph(nn.Module):
    """The network at inference as a function of tensors only: ``(state, *images) -> (B, chunk, action)``."""

    def __init__(self, model: nn.Module, text_embedding: Tensor | None):
        super().__init__()
        self.model = model
        self.text_embedding = text_embedding

    def forward(self, state: Tensor, *images: Tensor) -> Tensor:
        text = None if self.text_embedding is None else self.text_embedding.expand(state.shape[0], -1)
        with self.model.conditioned_on(text):
            return self.model({OBS_STATE: state, OBS_IMAGES: list(images)})[0]


def export_onnx(graph: InferenceGraph, state: Tensor, images: list[Tensor]) -> bytes:
    """The ONNX model of ``graph`` traced on these example inputs, batch dimension dynamic.

    Uses PyTorch's TorchScript-based exporter: it traces in seconds (the dynamo exporter took 30 s
    and specialised the batch size of the example); its deprecation warnings are silenced. Traced with
    autocast off: ``lerobot-eval`` runs a ``--policy.use_amp=true`` checkpoint under bf16 autocast, and a
    graph traced there has bf16 casts that ONNX Runtime's CPU convolutions reject.
    """
    names = ["state", *[f"image_{i}" for i in range(len(images))]]
    buffer = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad(), torch.autocast("cpu", enabled=False):
        warnings.simplefilter("ignore")
        torch.onnx.export(graph, (state, *images), buffer, input_names=names, output_names=["chunk"],
                          dynamic_axes={n: {0: "batch"} for n in [*names, "chunk"]}, dynamo=False,
                          opset_version=17)
    return buffer.getvalue()


def quantize_int8(blob: bytes) -> bytes:
    """``blob`` with its ``MatMul``/``Gemm`` nodes dynamically quantized to int8 (ONNX Runtime's quantizer).

    The quantizer works on files: the graph goes through a temporary directory, which is removed.
    Its shape-inference pre-pass runs first, as ONNX Runtime recommends; its log lines are silenced.
    """
    from onnxruntime.quantization import QuantType, quantize_dynamic
    from onnxruntime.quantization.shape_inference import quant_pre_process

    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)
    try:
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            src, pre, dst = (os.path.join(tmp, f"{n}.onnx") for n in ("fp32", "pre", "int8"))
            with open(src, "wb") as f:
                f.write(blob)
            quant_pre_process(src, pre)
            quantize_dynamic(pre, dst, weight_type=QuantType.QInt8, op_types_to_quantize=["MatMul", "Gemm"])
            with open(dst, "rb") as f:
                return f.read()
    finally:
        root.setLevel(level)


class OnnxChunkPredictor:
    """An ONNX Runtime session of a policy's ``InferenceGraph``, built from example inputs.

    ``int8``: the graph's matrix products dynamically quantized (``quantize_int8``).
    """

    def __init__(self, model: nn.Module, text_embedding: Tensor | None, state: Tensor, images: list[Tensor],
                 int8: bool = False):
        flag = f"--policy.inference_backend=onnxruntime{'_int8' if int8 else ''}"
        try:
            import onnxruntime as ort
            if int8:
                import onnx  # noqa: F401  (the quantizer's dependency)
        except ImportError as err:
            raise UserError(f"{flag} needs ONNX Runtime and onnx: {INSTALL_HINT}.") from err
        if state.device.type != "cpu":
            raise UserError(
                f"{flag} runs on the CPU, the policy is on {state.device.type}: "
                "use --policy.device=cpu, or --policy.inference_backend=torch on an accelerator."
            )
        self.int8 = int8
        graph = InferenceGraph(model, text_embedding).eval()
        blob = export_onnx(graph, state, images)
        if int8:
            blob = quantize_int8(blob)
        options = ort.SessionOptions()
        options.intra_op_num_threads = torch.get_num_threads()
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.log_severity_level = 3  # errors only
        self.session = ort.InferenceSession(blob, options, providers=["CPUExecutionProvider"])
        self.input_names = [i.name for i in self.session.get_inputs()]

    def __call__(self, state: Tensor, images: list[Tensor]) -> Tensor:
        arrays = [t.detach().to(torch.float32).contiguous().numpy() for t in (state, *images)]
        (chunk,) = self.session.run(["chunk"], dict(zip(self.input_names, arrays, strict=True)))
        return torch.from_numpy(chunk)
