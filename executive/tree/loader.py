"""``load_tree``: BehaviorTree.CPP v4 XML -> validated, runnable :class:`Tree` on py_trees."""

from __future__ import annotations

from collections import ChainMap
from typing import Any, Callable, Mapping

from py_trees.behaviour import Behaviour

from .base import NodeConfig
from .blackboard import Blackboard
from .conditions import install_conditions
from .errors import TreeError, TreeValidationError
from .library import TreeLibrary, TreeSource, load_library
from .ports import entry_type
from .registry import NodeRegistry
from .tree import Tree, TreeSignals
from .validation import resolve_node, validate_library
from .xml_parser import XmlElement


def load_tree(source: TreeSource, registry: NodeRegistry, *, inputs: Mapping[str, Any] | None = None,
              context: Mapping[str, Any] | None = None, main_tree: str | None = None,
              base_dir: str | None = None, declared_inputs: tuple[str, ...] | list[str] = (),
              status_listener: Callable[[str, str, str, str], None] | None = None) -> Tree:
    """Load, validate and build the tree in ``source`` (a file path, or XML text).

    * ``inputs``: initial root blackboard values (e.g. ``{"targets": [1, 2]}``); they count as
      written for validation. ``declared_inputs`` names further keys the caller will set later.
    * ``context``: handed to every node as ``self.context`` (a registration's own ``context``
      takes precedence), e.g. ``{"bus": client}``.
    * ``main_tree``: the BehaviorTree ID to run, overriding ``main_tree_to_execute``.
    * ``status_listener``: called as ``listener(node_name, node_id, previous, current)`` on each
      status change (BT.CPP status names); the same as ``tree.add_logger`` with a StatusChange.
    * ``base_dir``: where ``<include path>`` of XML *text* is resolved (default: the current
      directory; includes of a file are relative to that file).

    Raises :class:`TreeValidationError` (holding every :class:`TreeError`) for any bad tree and
    never anything else for bad input; errors raised by a node's constructor are reported the same way.
    """
    inputs = dict(inputs or {})
    library = load_library(source, main_tree=main_tree, base_dir=base_dir)
    errors = validate_library(library, registry, [*inputs, *declared_inputs])
    if errors:
        raise TreeValidationError(errors)
    assert library.main_id is not None
    tree = _Builder(library, registry, context or {}).build(inputs)
    if status_listener is not None:
        listener = status_listener
        tree.add_logger(lambda change: listener(change.node, change.node_id, change.previous, change.current))
    return tree


class _Builder:
    def __init__(self, library: TreeLibrary, registry: NodeRegistry, context: Mapping[str, Any]):
        self.library = library
        self.registry = registry
        self.context = context
        self.signals = TreeSignals()
        self.errors: list[TreeError] = []
        self.subtree_blackboards: list[tuple[str, Blackboard]] = []

    def build(self, inputs: Mapping[str, Any]) -> Tree:
        main_id = self.library.main_id
        assert main_id is not None
        blackboard = Blackboard()
        for key, value in inputs.items():
            blackboard.set(key, value)
        self.subtree_blackboards.append((main_id, blackboard))
        definition = self.library.trees[main_id]
        assert definition.root is not None
        root = self._build(definition.root, blackboard, main_id)
        if self.errors or root is None:
            raise TreeValidationError(self.errors)
        return Tree(root, blackboard, main_tree_id=main_id, file=self.library.main_file, signals=self.signals,
                    subtree_blackboards=self.subtree_blackboards, registry=self.registry)

    def _build(self, element: XmlElement, scope: Blackboard, tree_id: str) -> Behaviour | None:
        problems: list[TreeError] = []
        resolved = resolve_node(element, self.registry, problems)
        if resolved is None or problems:  # validated already; kept so a builder bug cannot crash oddly
            self.errors.extend(problems)
            return None
        manifest = resolved.manifest
        for binding in resolved.bindings.values():
            if binding.key:
                # BT.CPP creates the entry of every connected port when it creates the node (before
                # its children), typed like the port: a Script's '=' may then assign it before
                # anything gave it a value, and the first port to name a key gives its type.
                scope.declare(binding.key, entry_type(binding.spec.type))
        if resolved.subtree_id is not None:
            child_scope = Blackboard(resolved.subtree_id, scope, resolved.remapping, resolved.autoremap,
                                     resolved.subtree_literals)
            self.subtree_blackboards.append((resolved.subtree_id, child_scope))
            definition = self.library.trees[resolved.subtree_id]
            assert definition.root is not None
            sub_root = self._build(definition.root, child_scope, resolved.subtree_id)
            children = [sub_root]
        else:
            children = [self._build(child, scope, tree_id) for child in element.children]
        if any(child is None for child in children):
            return None
        config = NodeConfig(
            blackboard=scope,
            ports=resolved.bindings,
            context=ChainMap(dict(manifest.context), dict(self.context)) if manifest.context else self.context,
            file=element.file,
            line=element.line,
            tree_id=tree_id,
            wake_up=self.signals.wake_up,
            wake_up_at=self.signals.wake_up_at,
            cancel_wake_up=self.signals.cancel_wake_up,
            report_failure=self.signals.report_failure,
            attributes=dict(element.attrib),
        )
        try:
            node = manifest.create(resolved.name, config, children)  # type: ignore[arg-type]
            install_conditions(node, resolved.conditions, scope)
            return node
        except TreeValidationError as exc:
            self.errors.extend(exc.errors)
        except Exception as exc:  # a user node's constructor failed: report it like a tree error
            self.errors.append(TreeError(element.file, element.line, resolved.name,
                                         f"constructing '{manifest.id}' failed: {type(exc).__name__}: {exc}",
                                         "construction"))
        return None
