"""G-CompACT's chunk prediction run by ONNX Runtime (``--policy.inference_backend=onnxruntime``).

At the first prediction the eval-mode network is traced once into an ONNX graph
``(state, image_0, ..., image_{n-1}) -> chunk`` with a dynamic batch dimension: the prompt-set text
embedding and its FiLM modulation become constants of the graph, the CVAE latent is ACT's zero
vector at inference. The graph is kept in memory (no file) and run by ONNX Runtime's CPU
execution provider with as many intra-op threads as torch uses (``torch.get_num_threads()``).
ONNX Runtime fuses the convolutions with their folded batch norms and activations and the
attention's matmuls, which at the paper's sizes takes about half the CPU time of PyTorch's eager
forward for the same actions (``perf/policy_speed.py``; tested to 1e-4).

The session is dropped whenever the weights may change (``policy.train()``, ``load_state_dict``)
and rebuilt at the next prediction. Training never uses it.
"""

from __future__ import annotations

import io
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
    and specialised the batch size of the example); its deprecation warnings are silenced.
    """
    names = ["state", *[f"image_{i}" for i in range(len(images))]]
    buffer = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        torch.onnx.export(graph, (state, *images), buffer, input_names=names, output_names=["chunk"],
                          dynamic_axes={n: {0: "batch"} for n in [*names, "chunk"]}, dynamo=False,
                          opset_version=17)
    return buffer.getvalue()


class OnnxChunkPredictor:
    """An ONNX Runtime session of a policy's ``InferenceGraph``, built from example inputs."""

    def __init__(self, model: nn.Module, text_embedding: Tensor | None, state: Tensor, images: list[Tensor]):
        try:
            import onnxruntime as ort
        except ImportError as err:
            raise UserError(f"--policy.inference_backend=onnxruntime needs ONNX Runtime: {INSTALL_HINT}.") from err
        if state.device.type != "cpu":
            raise UserError(
                f"--policy.inference_backend=onnxruntime runs on the CPU, the policy is on {state.device.type}: "
                "use --policy.device=cpu, or --policy.inference_backend=torch on an accelerator."
            )
        graph = InferenceGraph(model, text_embedding).eval()
        blob = export_onnx(graph, state, images)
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
