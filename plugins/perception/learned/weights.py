"""Shipped weights: fp16 state dicts with the configuration that rebuilds their model.

The repository carries the trained detector and heads under ``plugins/perception/learned/weights/``
(see the ``MODEL_CARD.md`` there); they are loaded back into float32 modules for CPU inference.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

__all__ = ["WEIGHTS_DIR", "save_weights", "load_weights", "shipped"]

WEIGHTS_DIR = Path(__file__).with_name("weights")


def save_weights(path: Path, model: torch.nn.Module, meta: dict) -> None:
    """``model``'s parameters and buffers as fp16 (integer buffers unchanged), with ``meta``."""
    state = {k: (v.half() if v.is_floating_point() else v) for k, v in model.state_dict().items()}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save({"meta": meta, "state": state}, tmp)
    os.replace(tmp, path)


def load_weights(path: Path) -> tuple[dict, dict]:
    """``(meta, float32 state dict)`` of a weights file written by :func:`save_weights`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no weights file {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)  # tensors and plain data only: no code
    except Exception as exc:  # a truncated or foreign file: unpickling errors of every kind
        raise ValueError(f"{path} is not a readable weights file ({type(exc).__name__})") from None
    if not isinstance(blob, dict) or "state" not in blob or "meta" not in blob:
        raise ValueError(f"{path} is not a weights file of this project (no meta/state)")
    state = {k: (v.float() if v.is_floating_point() else v) for k, v in blob["state"].items()}
    return blob["meta"], state


def shipped(name: str) -> Path:
    """The path of a shipped weights file (``detector``, ``vmrn``, ``ggnn_vmrn``, ``hsrn``)."""
    return WEIGHTS_DIR / f"{name}.pt"
