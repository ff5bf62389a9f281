"""Tick overhead of the executive's tree runtime against plain py_trees and BehaviorTree.CPP.

Builds the same 100-node tree -- from BehaviorTree.CPP XML through ``executive.tree``, directly
from py_trees classes, and in BehaviorTree.CPP itself (``behaviortreepy``, a test dependency) --
ticks each many times and prints microseconds per node per tick and the ratios. Every node is
ticked on every tick: each Fallback's condition fails, so its Sequence of actions runs. BT.CPP is
timed twice: with the leaves as Python callbacks (the same leaf work as the others) and with its
own C++ AlwaysFailure / AlwaysSuccess leaves (the engine alone). Goal: <= 50 us per node per tick
for the executive.

    .venv/bin/python benchmarks/tick_overhead.py [--ticks 2000]
"""

from __future__ import annotations

import argparse
import time

import py_trees

from executive.tree import Condition, Status, SyncAction, default_registry, load_tree

GROUPS, ACTIONS_PER_GROUP = 11, 6  # 1 root + 11 * (Fallback + condition + Sequence + 6 actions) = 100 nodes


class IsDone(Condition):
    def check(self) -> bool:
        return False


class Work(SyncAction):
    def on_tick(self) -> Status:
        return Status.SUCCESS


def executive_tree():
    groups = "".join(
        "<Fallback><IsDone/><Sequence>" + "<Work/>" * ACTIONS_PER_GROUP + "</Sequence></Fallback>"
        for _ in range(GROUPS))
    registry = default_registry()
    registry.register(IsDone)
    registry.register(Work)
    tree = load_tree(f'<root BTCPP_format="4"><BehaviorTree><Sequence>{groups}</Sequence></BehaviorTree></root>',
                     registry)
    return tree, sum(1 for _ in tree.nodes())


def plain_py_trees():
    root = py_trees.composites.Sequence("root", memory=True)
    for g in range(GROUPS):
        fallback = py_trees.composites.Selector(f"fallback{g}", memory=True)
        fallback.add_child(py_trees.behaviours.Failure(f"done{g}"))
        sequence = py_trees.composites.Sequence(f"seq{g}", memory=True)
        for a in range(ACTIONS_PER_GROUP):
            sequence.add_child(py_trees.behaviours.Success(f"work{g}.{a}"))
        fallback.add_child(sequence)
        root.add_child(fallback)
    return root, sum(1 for _ in root.iterate())


def btcpp_tree(python_leaves: bool):
    """The same tree in BehaviorTree.CPP; None when behaviortreepy is not installed."""
    try:
        import behaviortreepy as bt
    except ImportError:
        return None
    factory = bt.BehaviorTreeFactory()
    if python_leaves:
        factory.register_simple_condition("IsDone", lambda node: bt.NodeStatus.FAILURE)
        factory.register_simple_action("Work", lambda node: bt.NodeStatus.SUCCESS)
        done, work = "<IsDone/>", "<Work/>"
    else:
        done, work = "<AlwaysFailure/>", "<AlwaysSuccess/>"
    groups = "".join(f"<Fallback>{done}<Sequence>" + work * ACTIONS_PER_GROUP + "</Sequence></Fallback>"
                     for _ in range(GROUPS))
    tree = factory.create_tree_from_text(
        f'<root BTCPP_format="4"><BehaviorTree ID="Main"><Sequence>{groups}</Sequence></BehaviorTree></root>')
    return factory, tree  # the factory must outlive the tree


def measure(tick, ticks: int) -> float:
    for _ in range(max(ticks // 10, 1)):  # warm up
        tick()
    start = time.perf_counter()
    for _ in range(ticks):
        tick()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()

    tree, tree_nodes = executive_tree()
    root, root_nodes = plain_py_trees()
    assert tree.tick() is Status.SUCCESS
    ours = measure(tree.tick, args.ticks)
    plain = measure(root.tick_once, args.ticks)
    assert root.status is Status.SUCCESS
    ours_us = ours / (args.ticks * tree_nodes) * 1e6
    plain_us = plain / (args.ticks * root_nodes) * 1e6
    print(f"nodes: executive {tree_nodes}, plain py_trees {root_nodes}; ticks: {args.ticks}")
    print(f"executive.tree : {ours_us:7.2f} us per node per tick ({ours / args.ticks * 1e3:.3f} ms per tick)")
    print(f"plain py_trees : {plain_us:7.2f} us per node per tick ({plain / args.ticks * 1e3:.3f} ms per tick)")
    print(f"ratio          : {ours_us / plain_us:7.2f}x   (goal: executive <= 50 us per node per tick: "
          f"{'met' if ours_us <= 50 else 'NOT met'})")
    for python_leaves, label in ((True, "Python leaves"), (False, "C++ leaves")):
        made = btcpp_tree(python_leaves)
        if made is None:
            print("BehaviorTree.CPP: behaviortreepy is not installed (pip install -e .[test])")
            break
        _, bt_tree = made
        assert bt_tree.tick_exactly_once().name == "SUCCESS"
        cpp = measure(bt_tree.tick_exactly_once, args.ticks)
        cpp_us = cpp / (args.ticks * tree_nodes) * 1e6
        print(f"BT.CPP ({label:13s}): {cpp_us:7.2f} us per node per tick; executive / BT.CPP = {ours_us / cpp_us:7.2f}x")


if __name__ == "__main__":
    main()
