"""A loaded tree as BehaviorTree.CPP writes it for Groot2: ``WriteTreeToXML(tree, true, true)``.

Groot2's publisher answers its tree request with this document and ``.btlog`` files start with it;
monitors find each node's live status through its ``_uid``. The layout follows BT.CPP 4.8:

* one ``<BehaviorTree ID=... _fullpath=...>`` per subtree *instance*, the main tree first
  (``_fullpath=""``), then in creation order; an instance's path is its parent's path, ``/``, and
  the SubTree's ``name`` or ``ID::uid``;
* each node as ``<RegistrationID name=... _uid=... port=value ...>`` with every input port, a
  missing one at its default, then the other ports given in the file and the ``_pre``/``_post``
  scripts; a SubTree node as ``<SubTree ID=... _fullpath=... _uid=... remapping...>`` with its
  instance's nodes under that instance's own ``<BehaviorTree>``, not under the SubTree element;
* a ``<TreeNodesModel>`` of every registered node type, built-ins included, sorted by ID.

Indented by four spaces, attributes escaped like tinyxml2 does (``& < > " '``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Iterator

from py_trees.behaviour import Behaviour

from .ports import PortDirection, to_string, type_name

if TYPE_CHECKING:
    from .tree import Tree

__all__ = ["SubtreeInstance", "subtree_instances", "tree_to_xml", "models_xml"]

# BT.CPP's pre- and post-condition attributes, in its enum order
_CONDITION_ATTRIBUTES = ("_failureIf", "_successIf", "_skipIf", "_while", "_onHalted", "_onFailure", "_onSuccess", "_post")
_MODEL_TAGS = {"action": "Action", "condition": "Condition", "control": "Control", "decorator": "Decorator",
               "subtree": "SubTree"}
_PORT_TAGS = {PortDirection.INPUT: "input_port", PortDirection.OUTPUT: "output_port", PortDirection.INOUT: "inout_port"}


@dataclass
class SubtreeInstance:
    """One instance of a ``<BehaviorTree>`` in the running tree (BT.CPP's ``Tree::Subtree``)."""

    tree_id: str
    path: str  # BT.CPP's instance_name: "" for the main tree
    root: Behaviour
    owner: Behaviour | None = None  # the SubTree node that made it; None for the main tree
    nodes: list[Behaviour] = field(default_factory=list)  # its own nodes, in uid order


def _is_subtree(node: Behaviour) -> bool:
    return getattr(node, "category", "") == "subtree"


def subtree_instances(tree: "Tree") -> list[SubtreeInstance]:
    """Every subtree instance, the main tree first, then in the order BT.CPP creates them."""
    instances: list[SubtreeInstance] = []

    def visit(instance: SubtreeInstance, node: Behaviour) -> None:
        instance.nodes.append(node)
        if _is_subtree(node):
            attrs = node.config.attributes
            own = attrs.get("name") or f"{attrs.get('ID', '')}::{tree.uid(node)}"
            path = f"{instance.path}/{own}" if instance.path else own
            child = SubtreeInstance(attrs.get("ID", ""), path, node.children[0], node)
            instances.append(child)
            visit(child, node.children[0])
            return
        for c in node.children:
            visit(instance, c)

    main = SubtreeInstance(tree.main_tree_id, "", tree.root)
    instances.append(main)
    visit(main, tree.root)
    return instances


def _escape(text: str, attribute: bool = True) -> str:
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return text.replace('"', "&quot;").replace("'", "&apos;") if attribute else text


def _attributes(pairs: list[tuple[str, str]]) -> str:
    return "".join(f' {name}="{_escape(value)}"' for name, value in pairs)


def _node_attributes(tree: "Tree", node: Behaviour, paths: dict[int, str]) -> list[tuple[str, str]]:
    attrs = dict(node.config.attributes)
    if _is_subtree(node):
        pairs = [("ID", attrs.get("ID", "")), ("_fullpath", paths[id(node)]), ("_uid", str(tree.uid(node)))]
        return pairs + [(k, v) for k, v in attrs.items() if not k.startswith("_") and k not in ("ID", "name")]
    pairs = [("name", node.name), ("_uid", str(tree.uid(node)))]
    manifest = tree.registry.get(node.node_id()) if tree.registry is not None else None
    written = set()
    for spec in manifest.ports if manifest is not None else ():
        if spec.name in attrs:
            pairs.append((spec.name, attrs[spec.name]))
        elif spec.direction is not PortDirection.OUTPUT and spec.has_default:
            pairs.append((spec.name, to_string(spec.default)))
        else:
            continue
        written.add(spec.name)
    pairs += [(k, v) for k, v in attrs.items()
              if k not in written and not k.startswith("_") and k not in ("ID", "name")]
    pairs += [(k, attrs[k]) for k in _CONDITION_ATTRIBUTES if k in attrs]
    return pairs


def _node_lines(tree: "Tree", node: Behaviour, depth: int, paths: dict[int, str]) -> Iterator[str]:
    pad = "    " * depth
    tag = node.node_id() if hasattr(node, "node_id") else type(node).__name__
    attrs = _attributes(_node_attributes(tree, node, paths))
    children = [] if _is_subtree(node) else list(node.children)
    if not children:
        yield f"{pad}<{tag}{attrs}/>"
        return
    yield f"{pad}<{tag}{attrs}>"
    for child in children:
        yield from _node_lines(tree, child, depth + 1, paths)
    yield f"{pad}</{tag}>"


def models_xml(registry, depth: int = 1) -> list[str]:
    """The ``<TreeNodesModel>`` element of every node type in ``registry`` (Groot2's palette)."""
    pad = "    " * depth
    lines = [f"{pad}<TreeNodesModel>"]
    for manifest in sorted(registry, key=lambda m: m.id):
        node_id = manifest.id
        tag = _MODEL_TAGS[manifest.category]
        if manifest.category == "subtree":  # its remappings are free attributes; _autoremap is its one port
            lines += [f'{pad}    <SubTree ID="{_escape(node_id)}">',
                      f'{pad}        <input_port name="_autoremap" type="bool" default="false">'
                      "If true, all the ports with the same name will be remapped</input_port>",
                      f"{pad}    </SubTree>"]
            continue
        if not manifest.ports:
            lines.append(f'{pad}    <{tag} ID="{_escape(node_id)}"/>')
            continue
        lines.append(f'{pad}    <{tag} ID="{_escape(node_id)}">')
        for spec in manifest.ports:
            port = [("name", spec.name), ("type", type_name(spec.type))]
            if spec.has_default:
                port.append(("default", to_string(spec.default)))
            port_tag = _PORT_TAGS[spec.direction]
            if spec.description:
                lines.append(f"{pad}        <{port_tag}{_attributes(port)}>{_escape(spec.description, False)}</{port_tag}>")
            else:
                lines.append(f"{pad}        <{port_tag}{_attributes(port)}/>")
        lines.append(f"{pad}    </{tag}>")
    lines.append(f"{pad}</TreeNodesModel>")
    return lines


def tree_to_xml(tree: "Tree") -> str:
    """The running tree as BT.CPP's ``WriteTreeToXML(tree, add_metadata=true, add_builtin_models=true)``."""
    instances = subtree_instances(tree)
    paths = {id(inst.owner): inst.path for inst in instances[1:]}
    lines = ['<root BTCPP_format="4">']
    for inst in instances:
        lines.append(f'    <BehaviorTree ID="{_escape(inst.tree_id)}" _fullpath="{_escape(inst.path)}">')
        lines.extend(_node_lines(tree, inst.root, 2, paths))
        lines.append("    </BehaviorTree>")
    if tree.registry is not None:
        lines.extend(models_xml(tree.registry))
    lines.append("</root>")
    return "\n".join(lines) + "\n"

