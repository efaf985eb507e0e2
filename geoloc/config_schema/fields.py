"""Field helpers of the schemas: a type for OmegaConf, and what OmegaConf cannot check (ranges, choices).

OmegaConf checks a structured config's types and keys, not its ranges, and does not run a dataclass's
``__post_init__`` on merge; so a field carries its range or its choices in its dataclass metadata, and
``geoloc.config_schema.check`` (the validation layer) reads them after the merge. ``each=True`` checks
every element of a list value (or the value itself when it is a scalar).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Rule:
    """What a value must satisfy beyond its type: bounds (open or closed), choices, null allowed."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[Any, ...] = ()
    null: bool = False
    each: bool = False
    note: str = ""

    def accepts(self, value: Any) -> bool:
        if value is None:
            return self.null
        if self.choices:
            return any(_same(value, c) for c in self.choices)
        if isinstance(value, bool) or not isinstance(value, int | float):
            return True  # the type is OmegaConf's to check (an Any field holding a string: no bound applies)
        if isinstance(value, float) and math.isnan(value):
            return False
        return ((self.ge is None or value >= self.ge) and (self.gt is None or value > self.gt)
                and (self.le is None or value <= self.le) and (self.lt is None or value < self.lt))

    def describe(self) -> str:
        """``> 0``, ``in (0, 100]``, ``one of paper, hmm``, with ``or null`` where null is allowed."""
        if self.choices:
            text = "one of " + ", ".join(_show(c) for c in self.choices)
        else:
            low = f"[{_num(self.ge)}" if self.ge is not None else f"({_num(self.gt)}" if self.gt is not None else None
            high = f"{_num(self.le)}]" if self.le is not None else f"{_num(self.lt)})" if self.lt is not None else None
            if low and high:
                text = f"in {low}, {high}"
            elif low:
                text = f"{'>=' if self.ge is not None else '>'} {low[1:]}"
            elif high:
                text = f"{'<=' if self.le is not None else '<'} {high[:-1]}"
            else:
                text = "any value"
        if self.each:
            text = f"a value or a list of values {text}" if not self.choices else f"a list of values each {text}"
        text += " or null" if self.null else ""
        return f"{text} ({self.note})" if self.note else text


def _same(value: Any, choice: Any) -> bool:
    if isinstance(choice, bool) or isinstance(value, bool):
        return value is choice
    return value == choice or (isinstance(choice, str) and str(value) == choice)


def _num(x: float | None) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _show(value: Any) -> str:
    return "null" if value is None else str(value).lower() if isinstance(value, bool) else str(value)


def rule_of(f: dataclasses.Field) -> Rule | None:
    return f.metadata.get("rule")


def ranged(default: Any = dataclasses.MISSING, *, factory: Any = dataclasses.MISSING, **rule: Any) -> Any:
    """A field with a ``Rule`` (``ge=0``, ``gt=0, le=100``, ``null=True``, ``each=True``, ``note=...``)."""
    kwargs: dict[str, Any] = {"metadata": {"rule": Rule(**rule)}}
    if factory is not dataclasses.MISSING:
        kwargs["default_factory"] = factory
    else:
        kwargs["default"] = default
    return dataclasses.field(**kwargs)


def one_of(default: Any, *choices: Any, null: bool = False, each: bool = False, note: str = "") -> Any:
    """A field whose value must be one of ``choices`` (each element of a list with ``each=True``)."""
    if isinstance(default, list):
        return ranged(factory=lambda: list(default), choices=choices, null=null, each=each, note=note)
    return ranged(default, choices=choices, null=null, each=each, note=note)


def listed(*values: Any, **rule: Any) -> Any:
    """A list field with default ``values`` (and a rule for each element when given)."""
    if rule:
        return ranged(factory=lambda: list(values), each=True, **rule)
    return dataclasses.field(default_factory=lambda: list(values))


def node(cls: type) -> Any:
    """A nested schema field (its defaults from ``cls()``)."""
    return dataclasses.field(default_factory=cls)
