"""torchvision without torch's compiler stack: the perception's start skips what it never calls.

``torchvision.ops.roi_align`` imports ``torch._dynamo.utils`` at import time, for one function it
calls only where torchvision's compiled operators are missing (its pure-Python fallback).  That
import loads the whole of ``torch._dynamo``, most of the seconds a perception plugin takes to
start.  :func:`prepare` puts a stand-in ``torch._dynamo.utils`` in its place
(:func:`executive.deferred_imports.defer`): the real one is imported where something uses it
(``torch.compile``, or that fallback).  It runs when this package is first imported, and does
nothing where ``torch._dynamo`` is imported already or ``TABLETOP_FULL_TORCH`` is set.
"""

from __future__ import annotations

import os
import sys

from executive.deferred_imports import defer

__all__ = ["prepare"]


def prepare() -> None:
    """Defer ``torch._dynamo.utils``, once, before torchvision is first imported."""
    if "torch._dynamo" in sys.modules or os.environ.get("TABLETOP_FULL_TORCH"):
        return
    defer("torch._dynamo.utils", functions=("is_compile_supported",), import_parent=False)


prepare()
