"""Task-text embeddings for FiLM: a frozen CLIP text tower behind a per-string cache.

``TaskTextEmbedder(encoder_id, dim)`` maps task strings to ``(dim,)`` float32 embeddings:

* ``encoder_id`` set: ``transformers`` ``CLIPTextModelWithProjection`` + ``AutoTokenizer`` loaded by Hub
  id or local directory, on first use (lazily, so a checkpoint whose inference embedding is stored
  needs neither the encoder nor the network), frozen, in eval mode. ``t = text_embeds / |text_embeds|``
  (the unit-norm CLIP embedding).
* ``encoder_id`` ``None``: ``t`` = a unit Gaussian vector seeded by SHA-256 of the string, divided by
  ``sqrt(dim)`` so its norm is ~1 like CLIP's; deterministic across processes and machines, distinct
  per string, so FiLM still conditions on the task without any model.

Each distinct string is encoded once and cached (``encode_calls`` counts encoder invocations). The
encoder is held outside the policy's module tree: its weights are not saved in checkpoints, not moved
by ``policy.to``, and not seen by the optimizer.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Sequence

import torch

logger = logging.getLogger(__name__)


def hashed_text_embedding(text: str, dim: int) -> torch.Tensor:
    """Deterministic pseudo-embedding of ``text``: N(0, I/dim) seeded by SHA-256(text), shape (dim,)."""
    seed = int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "little")
    generator = torch.Generator().manual_seed(seed)
    return torch.randn(dim, generator=generator) / dim**0.5


class TaskTextEmbedder:
    """Cached task-string -> embedding map (see module docstring)."""

    def __init__(self, encoder_id: str | None, dim: int, max_length: int = 77):
        self.encoder_id = encoder_id
        self.dim = dim
        self.max_length = max_length
        self.cache: dict[str, torch.Tensor] = {}
        self.encode_calls = 0
        self._model = None
        self._tokenizer = None

    def _load(self) -> None:
        from transformers import AutoTokenizer, CLIPTextModelWithProjection

        logger.info("Loading the frozen text encoder %s", self.encoder_id)
        try:
            self._tokenizer = AutoTokenizer.from_pretrained(self.encoder_id)
            model = CLIPTextModelWithProjection.from_pretrained(self.encoder_id)
        except OSError as err:
            raise OSError(
                f"Could not load the text encoder `text_encoder={self.encoder_id!r}` (Hub id or local "
                "directory with a CLIPTextModelWithProjection and its tokenizer). Offline, point it to a "
                "local copy, or set `--policy.text_encoder=null` for hashed per-task embeddings."
            ) from err
        out_dim = model.config.projection_dim
        if out_dim != self.dim:
            raise ValueError(
                f"The text encoder {self.encoder_id!r} produces {out_dim}-d embeddings but "
                f"`text_embedding_dim={self.dim}`: set `--policy.text_embedding_dim={out_dim}`."
            )
        model.eval().requires_grad_(False)
        self._model = model

    @torch.no_grad()
    def _encode(self, texts: list[str]) -> torch.Tensor:
        self.encode_calls += 1
        if self.encoder_id is None:
            return torch.stack([hashed_text_embedding(t, self.dim) for t in texts])
        if self._model is None:
            self._load()
        tokens = self._tokenizer(
            texts, padding=True, truncation=True, max_length=self.max_length, return_tensors="pt"
        )
        tokens = {k: v for k, v in tokens.items() if k in ("input_ids", "attention_mask")}
        embeds = self._model(**tokens).text_embeds.float()
        return embeds / embeds.norm(dim=-1, keepdim=True).clamp_min(1e-12)

    def embed(self, texts: Sequence[str]) -> torch.Tensor:
        """``(len(texts), dim)`` embeddings (CPU, float32); only strings not seen before are encoded."""
        if isinstance(texts, str):
            raise TypeError("embed() takes a sequence of task strings, got a single str: wrap it in a list.")
        new = list(dict.fromkeys(t for t in texts if t not in self.cache))
        if new:
            for text, emb in zip(new, self._encode(new), strict=True):
                self.cache[text] = emb
        return torch.stack([self.cache[t] for t in texts])

    def mean_embedding(self, texts: Sequence[str]) -> torch.Tensor:
        """``(dim,)`` mean of the embeddings of ``texts`` (the paper's inference conditioning)."""
        return self.embed(list(texts)).mean(0)
