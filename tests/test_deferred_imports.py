"""Stand-in modules that import the real one at first use (executive/deferred_imports.py), and the
perception's start without torch's compiler stack (plugins/perception/learned/lean_imports.py)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def _run(code: str, env: dict | None = None) -> dict:
    import os

    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300,
                         env={**os.environ, **(env or {})})
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


DEFERRED = """
import json, sys
from executive.deferred_imports import defer
stand_in = defer("xml.dom.minidom", functions=("parseString",), import_parent=False)
before = {"dom": "xml.dom" in sys.modules, "loaded": "Document" in vars(stand_in)}
from xml.dom.minidom import parseString   # bound at import, the module not loaded yet
bound = {"dom": "xml.dom" in sys.modules}
tag = parseString("<table><plate/></table>").documentElement.firstChild.tagName
import xml.dom.minidom as minidom
print(json.dumps({"before": before, "bound": bound, "tag": tag, "after": "xml.dom" in sys.modules,
                  "document": minidom.Document.__name__, "again": defer("xml.dom.minidom") is None}))
"""


def test_a_deferred_module_loads_at_its_first_use_and_then_is_the_real_one():
    got = _run(DEFERRED)
    assert got["before"] == {"dom": False, "loaded": False}
    assert got["bound"] == {"dom": False}  # `from m import f` did not load m or its package
    assert got["tag"] == "plate" and got["after"]  # the call loaded the real module and ran it
    assert got["document"] == "Document" and got["again"]  # the stand-in took on its namespace


def test_a_module_that_is_not_installed_is_not_deferred():
    got = _run("import json\nfrom executive.deferred_imports import defer\n"
               "print(json.dumps({'none': defer('no_such_package.sub') is None}))")
    assert got["none"]


PERCEPTION = """
import json, sys
import numpy as np
from plugins.perception.learned.plugin import HsrnPerception
plugin = HsrnPerception()
graph = plugin.perceive_image(np.zeros((480, 640, 3), dtype=np.uint8))
after_perceive = "torch._dynamo" in sys.modules
import torch
doubled = torch.compile(lambda x: x * 2, backend="eager")(torch.ones(2)).tolist()
print(json.dumps({"after_perceive": after_perceive, "objects": len(graph.objects), "doubled": doubled,
                  "compiler": "torch._dynamo" in sys.modules}))
"""


def test_the_perception_detects_without_torchs_compiler_stack_and_compiling_still_works():
    pytest.importorskip("torchvision")
    got = _run(PERCEPTION)
    assert got["after_perceive"] is False  # torchvision's RoIAlign ran without torch._dynamo
    # a black frame: nothing detected
    assert got["objects"] == 0 and got["doubled"] == [2.0, 2.0] and got["compiler"]


def test_the_whole_torch_is_imported_where_asked_for():
    pytest.importorskip("torchvision")
    got = _run("import json, sys\nimport plugins.perception.learned.model\n"
               "print(json.dumps({'compiler': 'torch._dynamo' in sys.modules}))", {"TABLETOP_FULL_TORCH": "1"})
    assert got["compiler"]
