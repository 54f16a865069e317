"""Where a reference model's checkpoint is: a directory or a Hub repo id, decided the way users expect.

Read by the DiffEDF provider (:meth:`~lerobot_equicontact.reference.diffedf.DiffEDFReference.from_pretrained`),
the env's ``--env.reference=diffedf:<...>`` check (``envs.validation``) and ``train-edf --init``.
Light module: ``os`` and ``re`` only.
"""

from __future__ import annotations

import os
import re

from ..errors import UserError

__all__ = ["CheckpointNotFoundError", "checkpoint_source"]

# huggingface_hub's repo-id rule (validate_repo_id): letters, digits, '-', '_', '.', no leading or
# trailing '-'/'.', no '--' or '..', at most 96 characters per part.
_HUB_PART = r"(?!.*(--|\.\.))[A-Za-z0-9](?:[\w.-]{0,94}[A-Za-z0-9])?"
_HUB_ID = re.compile(rf"^{_HUB_PART}/{_HUB_PART}$")


class CheckpointNotFoundError(UserError, FileNotFoundError):
    """A checkpoint that is neither a directory nor a reachable Hub repo (a user error and a
    ``FileNotFoundError``, what ``huggingface_hub`` raises for an uncached repo offline)."""


def _looks_like_path(s: str) -> bool:
    if s.startswith(("/", ".", "~")) or s.endswith("/"):
        return True
    if any(sep in s for sep in {os.sep, os.altsep or "/", "\\"} - {"/"}):  # an OS separator other than '/'
        return True
    if re.match(r"^[A-Za-z]:", s):  # a Windows drive
        return True
    return s.count("/") > 1


def checkpoint_source(checkpoint: str, name: str) -> tuple[str, str]:
    """``("path", directory)`` or ``("hub", repo_id)`` for a checkpoint string, as users expect.

    A path is something that exists, or that looks like one (starts with ``/``, ``.`` or ``~``,
    has more than one ``/``, an OS separator other than ``/``, or a drive letter); a missing path
    raises, naming ``name`` and the directory. Otherwise a valid ``user/name`` is a Hub repo id
    (resolved later, by the loader). Anything else raises.
    """
    s = str(checkpoint)
    expanded = os.path.expanduser(s)
    if os.path.exists(expanded):
        if not os.path.isdir(expanded):
            raise UserError(f"{name}: {s!r} is a file; name the checkpoint directory (the folder written by "
                            "`lerobot-equicontact train-edf --output-dir DIR`, with config.json and model.safetensors).")
        return "path", expanded
    if _looks_like_path(s) or not _HUB_ID.match(s):
        why = "does not exist" if _looks_like_path(s) else "does not exist and is not a Hub repo id"
        raise CheckpointNotFoundError(
            f"{name}: the checkpoint directory {os.path.abspath(expanded)} {why}; give an existing directory "
            "(`lerobot-equicontact train-edf --output-dir DIR` writes one) or a Hub repo id such as user/name."
        )
    return "hub", s
