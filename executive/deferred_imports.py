"""Modules that stand in for a real one until it is used: a plugin's start skips what it never calls.

Some libraries import heavy modules at import time that a plugin's path never uses (a plotting
module, a compiler stack).  :func:`defer` puts a :class:`DeferredModule` in ``sys.modules`` under
the module's name; the first attribute asked of it that it does not have imports the real module
and the stand-in takes on its namespace, so code that does use the module still gets it, only
later.  ``functions`` are names an importer binds at import time (``from m import f``): the stand-in
offers each as a function that loads the real module when called.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
import sys
import types

__all__ = ["DeferredModule", "defer"]


class DeferredModule(types.ModuleType):
    """Stands in for a module until an attribute it does not have is asked for.

    Unlike :class:`importlib.util.LazyLoader` it answers ``__spec__``, ``__file__`` and, for a plain
    module, the absence of ``__path__`` itself: the import statement (``_initializing``, ``from m
    import f``) and ``inspect.getmodule`` ask modules for those and would load it at once."""

    def _load(self) -> types.ModuleType:
        name = self.__name__
        if sys.modules.get(name) is self:
            del sys.modules[name]
            real = importlib.import_module(name)
            self.__dict__.update(real.__dict__)
        return sys.modules[name]

    def __getattr__(self, attr: str):
        if attr == "__path__" and self.__spec__.submodule_search_locations is None:
            # ``from m import f`` asks whether m is a package: a plain module is not, unloaded
            raise AttributeError(attr)
        return getattr(self._load(), attr)


def _spec_without_parents(name: str):
    """The module spec of ``name`` found along its packages' paths, importing none of them."""
    top, *rest = name.split(".")
    spec = importlib.util.find_spec(top) if top not in sys.modules else sys.modules[top].__spec__
    path = top
    for part in rest:
        if spec is None or not spec.submodule_search_locations:
            return None
        path = f"{path}.{part}"
        spec = importlib.machinery.PathFinder.find_spec(path, list(spec.submodule_search_locations))
    return spec


def defer(name: str, functions: tuple[str, ...] = (), import_parent: bool = True) -> DeferredModule | None:
    """Register a stand-in for ``name`` (None where it is imported already or not installed).

    ``import_parent``: import its parent package first and make the stand-in its attribute, as
    a real submodule would be (``import a.b`` then ``a.b.f``); False where the parent is the heavy
    part (then ``import a.b as m`` and ``from a.b import f`` still work)."""
    if name in sys.modules:
        return None
    parent, _, child = name.rpartition(".")
    if parent and import_parent:
        try:
            importlib.import_module(parent)
        except ImportError:
            return None
    spec = _spec_without_parents(name)
    if spec is None:
        return None
    module = DeferredModule(name)
    module.__spec__, module.__file__, module.__loader__ = spec, spec.origin, spec.loader
    module.__package__ = parent
    for function in functions:
        setattr(module, function, _loading_function(module, function))
    sys.modules[name] = module
    if parent in sys.modules:
        setattr(sys.modules[parent], child, module)
    return module


def _loading_function(module: DeferredModule, function: str):
    def call(*args, **kwargs):
        return getattr(module._load(), function)(*args, **kwargs)

    call.__name__ = call.__qualname__ = function
    call.__doc__ = f"{module.__name__}.{function}, imported at its first call"
    return call
