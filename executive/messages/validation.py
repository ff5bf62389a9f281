"""Validation helpers of every message: :class:`MessageError` names the offending field."""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Sequence

import numpy as np


RELATION_KINDS = ("stable", "weak")
# "object i is ordinary parent / ordinary child / natural parent / natural child / unrelated of j"
PAIR_CLASSES = ("op", "oc", "np", "nc", "none")
DESTINATIONS = ("target", "non_target")
PROB_TOLERANCE = 1e-3


class MessageError(ValueError):
    """A message or file failed validation; ``field`` names the bad entry."""

    def __init__(self, field_path: str, problem: str):
        self.field = field_path
        self.problem = problem
        super().__init__(f"{field_path}: {problem}" if field_path else problem)


def _require_mapping(value: Any, where: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise MessageError(where, f"expected an object, got {type(value).__name__}")
    return value


def _require_list(value: Any, where: str) -> list:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise MessageError(where, f"expected a list, got {type(value).__name__}")
    return list(value)


def _require_int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise MessageError(where, f"expected an integer, got {value!r}")
    return int(value)


def _require_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise MessageError(where, f"expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise MessageError(where, f"expected a finite number, got {value!r}")
    return number


def _require_bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise MessageError(where, f"expected true or false, got {value!r}")
    return value


def _require_str(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise MessageError(where, f"expected a non-empty string, got {value!r}")
    return value


def _require_choice(value: Any, choices: Sequence[str], where: str) -> str:
    if value not in choices:
        raise MessageError(where, f"expected one of {', '.join(choices)}, got {value!r}")
    return value


def _check_version(data: Mapping, expected: int, what: str) -> None:
    if "version" not in data:
        raise MessageError("version", f"missing; {what} needs version {expected}")
    if data["version"] != expected:
        raise MessageError("version", f"unknown {what} version {data['version']!r} (supported: {expected})")


def _check_keys(data: Mapping, allowed: Iterable[str], where: str) -> None:
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        prefix = f"{where}." if where else ""
        raise MessageError(f"{prefix}{unknown[0]}", "unknown field")


def _require_array(value: Any, where: str, dtype=None, ndim: int | None = None, shape_tail=None) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise MessageError(where, f"expected a numpy array, got {type(value).__name__}")
    if dtype is not None and value.dtype != np.dtype(dtype):
        raise MessageError(where, f"expected dtype {np.dtype(dtype)}, got {value.dtype}")
    if ndim is not None and value.ndim != ndim:
        raise MessageError(where, f"expected {ndim} dimensions, got shape {value.shape}")
    if shape_tail is not None and tuple(value.shape[-len(shape_tail):]) != tuple(shape_tail):
        raise MessageError(where, f"expected shape (..., {', '.join(map(str, shape_tail))}), got {value.shape}")
    return value
