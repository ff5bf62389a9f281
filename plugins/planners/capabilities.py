"""The robot's capability model: per-category grasp success, carry retention and recall.

Read from a robot's capability file (its ``CAPABILITIES_FILE``, which ``executive run`` passes
as the planner's ``success_rates_file`` option) and a perception's measured recall (its
``RECALL_FILE``, passed as ``recall_file``; the packaged ``category_recall.json`` is the
provisional default for a perception that measured none).  The packaged
``grasp_success_rates.json`` beside this module is only the default for a robot that measured
nothing: every grasp and carry 0.9, marked provisional.  A file that says ``"provisional": true``
holds hand-chosen stand-ins, not measurements; reports say so.

Carry retention may depend on what is carried (an apple rolls off a lifted plate, a bowl may
not): a category entry's ``carry_by_child`` (``{child category: rate}``) refines its ``carry``,
which stays the rate for every other child.

A child grasped alone where it lies on its supporter (``child_alone``, ``{child category:
{"grasp": p, "drag": q}}`` under the supporter) is another grasp than the same object alone on
the table: a spoon leaning in a bowl is much harder to pinch, and the inner bowl of a nest
cannot be lifted without the outer one (``drag``: the share of those grasps that lift the
supporter too).  A pair the file does not list uses the child's own grasp rate and is not
dragged.

A recall file's ``confusion`` (``{category: {other name: share}}``, measured with the recall)
adds to the category's recall the shares of its objects the detector calls by another name:
the tree's target tracking follows them under those names.

Categories the file does not list fall back on their *kind* (fruit, cutlery, as
:data:`executive.vocabulary.CATEGORY_KINDS` says): the grasp rate is the mean measured rate of
the listed categories of that kind, and a child's carry rate is the one measured for its kind on that carrier.  The simulated
world has no peach, plum or chopsticks, so the calibration cannot measure them; a peach on a
plate falls off like the apple does, not at the plate's pooled rate over all children.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from executive.messages import MessageError

from executive.vocabulary import CATEGORY_KINDS

PACKAGE_DIR = Path(__file__).resolve().parent
DEFAULT_SUCCESS_RATES = PACKAGE_DIR / "grasp_success_rates.json"
DEFAULT_RECALL = PACKAGE_DIR / "category_recall.json"

__all__ = ["Capabilities", "DEFAULT_SUCCESS_RATES", "DEFAULT_RECALL", "kind_of"]

# the kinds whose members share measured rates (a peach rolls like the apple measured)
_KINDS = {c: k for c, k in CATEGORY_KINDS.items() if k in ("fruit", "cutlery")}


def kind_of(category: str) -> str | None:
    """The kind (``fruit``, ``cutlery``) of a small tableware category, None for the rest."""
    return _KINDS.get(category)


def _probability(value: Any, where: str, zero: bool = False) -> float:
    """A probability in (0, 1], or in [0, 1] with ``zero`` (a drag that never happened)."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not number or not ((0.0 <= value) if zero else (0.0 < value)) or value > 1.0:
        raise MessageError(where, f"expected a probability in {'[0' if zero else '(0'}, 1], got {value!r}")
    return float(value)


def _read(path: Path) -> Mapping:
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise MessageError("", f"cannot read {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise MessageError("", f"{path} is not valid JSON: {exc}") from None
    if not isinstance(data, Mapping) or not isinstance(data.get("categories"), Mapping):
        raise MessageError("categories", f"{path} needs a 'categories' object")
    return data


@dataclass(frozen=True)
class Capabilities:
    """Lookup of ``grasp(category)``, ``carry(category)`` and ``recall(category)``."""

    grasp_rates: Mapping[str, float] = field(default_factory=dict)
    carry_rates: Mapping[str, float] = field(default_factory=dict)
    carry_by_child: Mapping[tuple[str, str], float] = field(default_factory=dict)
    carry_by_kind: Mapping[tuple[str, str], float] = field(default_factory=dict)  # (carrier, child kind)
    grasp_by_kind: Mapping[str, float] = field(default_factory=dict)
    alone_by_child: Mapping[tuple[str, str], tuple[float, float]] = field(default_factory=dict)  # -> (grasp, drag)
    alone_by_kind: Mapping[tuple[str, str], tuple[float, float]] = field(default_factory=dict)  # (supporter, kind)
    recalls: Mapping[str, float] = field(default_factory=dict)
    default_grasp: float = 1.0
    default_carry: float = 1.0
    default_recall: float = 1.0
    provisional: bool = False

    def grasp(self, category: str) -> float:
        rate = self.grasp_rates.get(category)
        if rate is None:
            rate = self.grasp_by_kind.get(kind_of(category), self.default_grasp)
        return rate

    def carry(self, category: str, child: str | None = None) -> float:
        """P(an object stably on one of ``category`` stays while it is carried); ``child``: that object's category."""
        if child is not None:
            rate = self.carry_by_child.get((category, child))
            if rate is None:
                rate = self.carry_by_kind.get((category, kind_of(child)))
            if rate is not None:
                return rate
        return self.carry_rates.get(category, self.default_carry)

    def _alone(self, supporter: str, child: str) -> tuple[float, float] | None:
        found = self.alone_by_child.get((supporter, child))
        return found if found is not None else self.alone_by_kind.get((supporter, kind_of(child)))

    def grasp_alone(self, supporter: str, child: str) -> float:
        """P(a grasp of ``child`` alone holds) while it rests stably on a ``supporter``."""
        found = self._alone(supporter, child)
        return found[0] if found is not None else self.grasp(child)

    def drag(self, supporter: str, child: str) -> float:
        """P(that grasp lifts the supporter too); 0 where the file does not say."""
        found = self._alone(supporter, child)
        return found[1] if found is not None else 0.0

    def recall(self, category: str) -> float:
        return self.recalls.get(category, self.default_recall)

    @classmethod
    def ideal(cls) -> "Capabilities":
        """A robot that never fails and a detector that never misses: the principle's world."""
        return cls()

    @classmethod
    def load(cls, success_rates_file: str | Path | None = None, recall_file: str | Path | None = None) -> "Capabilities":
        rates_path = Path(success_rates_file) if success_rates_file else DEFAULT_SUCCESS_RATES
        recall_path = Path(recall_file) if recall_file else DEFAULT_RECALL
        rates = _read(rates_path)
        grasp: dict[str, float] = {}
        carry: dict[str, float] = {}
        by_child: dict[tuple[str, str], float] = {}
        alone: dict[tuple[str, str], tuple[float, float]] = {}
        default = rates.get("default", {"grasp": 1.0, "carry": 1.0})
        d_grasp = _probability(default.get("grasp", 1.0), "default.grasp")
        d_carry = _probability(default.get("carry", 1.0), "default.carry")
        for name, entry in rates["categories"].items():
            where = f"categories.{name}"
            if isinstance(entry, (int, float)) and not isinstance(entry, bool):
                entry = {"grasp": entry}  # a bare number is the grasp rate
            if not isinstance(entry, Mapping):
                raise MessageError(where, f"expected {{'grasp': p, 'carry': q}}, got {entry!r}")
            grasp[name] = _probability(entry.get("grasp", d_grasp), f"{where}.grasp")
            carry[name] = _probability(entry.get("carry", d_carry), f"{where}.carry")
            children = entry.get("carry_by_child", {})
            if not isinstance(children, Mapping):
                raise MessageError(f"{where}.carry_by_child", f"expected {{child category: rate}}, got {children!r}")
            for child, value in children.items():
                rate = value.get("carry") if isinstance(value, Mapping) else value
                by_child[(name, str(child))] = _probability(rate, f"{where}.carry_by_child.{child}")
            lone = entry.get("child_alone", {})
            if not isinstance(lone, Mapping) or not all(isinstance(v, Mapping) for v in lone.values()):
                raise MessageError(f"{where}.child_alone", f"expected {{child category: {{'grasp': p, 'drag': q}}}}, got {lone!r}")
            for child, value in lone.items():
                alone[(name, str(child))] = (_probability(value.get("grasp"), f"{where}.child_alone.{child}.grasp"),
                                             _probability(value.get("drag", 0.0), f"{where}.child_alone.{child}.drag", zero=True))
        # kind-level rates for categories the file does not list: the measured categories'
        # grasp mean per kind, and per carrier the rate of each child kind (calibrated per kind,
        # so every listed child of one kind has the same rate; the mean keeps hand-written files sane)
        kind_grasps: dict[str, list[float]] = {}
        for name, rate in grasp.items():
            if kind_of(name) is not None:
                kind_grasps.setdefault(kind_of(name), []).append(rate)
        kind_carries: dict[tuple[str, str], list[float]] = {}
        for (carrier, child), rate in by_child.items():
            if kind_of(child) is not None:
                kind_carries.setdefault((carrier, kind_of(child)), []).append(rate)
        kind_alone: dict[tuple[str, str], list[tuple[float, float]]] = {}
        for (supporter, child), pair in alone.items():
            if kind_of(child) is not None:
                kind_alone.setdefault((supporter, kind_of(child)), []).append(pair)
        recall_data = _read(recall_path)
        recalls = {n: _probability(v, f"categories.{n}") for n, v in recall_data["categories"].items()}
        # the target tracking follows an object under a name the detector was measured to give
        # its category: seen under that name, it is seen all the same
        for n, row in (recall_data.get("confusion") or {}).items():
            if n in recalls and isinstance(row, Mapping):
                recalls[n] = min(1.0, recalls[n] + sum(_probability(v, f"confusion.{n}.{o}", zero=True) for o, v in row.items()))
        return cls(
            grasp_rates=MappingProxyType(grasp),
            carry_rates=MappingProxyType(carry),
            carry_by_child=MappingProxyType(by_child),
            carry_by_kind=MappingProxyType({k: sum(v) / len(v) for k, v in kind_carries.items()}),
            grasp_by_kind=MappingProxyType({k: sum(v) / len(v) for k, v in kind_grasps.items()}),
            alone_by_child=MappingProxyType(alone),
            alone_by_kind=MappingProxyType({k: tuple(sum(x) / len(v) for x in zip(*v)) for k, v in kind_alone.items()}),
            recalls=MappingProxyType(recalls),
            default_grasp=d_grasp,
            default_carry=d_carry,
            default_recall=_probability(recall_data.get("default", 1.0), "default"),
            provisional=bool(rates.get("provisional")) or bool(recall_data.get("provisional")),
        )
