"""Warnings of the world stage: every fallback taken on bad input, named by file and element.

A real extract can have thousands of elements with the same problem (say, unparseable heights);
the log keeps the first ``limit`` messages of each kind and then one line counting the rest, so
the manifest stays readable while every fallback is still counted.
"""

from __future__ import annotations

from collections import Counter


class WarningLog:
    """Collects ``add(kind, message)`` calls; ``messages()`` lists them with ``source: `` in front."""

    def __init__(self, source: str, limit: int = 20) -> None:
        self.source = source
        self.limit = limit
        self._messages: list[str] = []
        self._counts: Counter[str] = Counter()
        self._order: list[str] = []

    def add(self, kind: str, message: str) -> None:
        if kind not in self._counts:
            self._order.append(kind)
        self._counts[kind] += 1
        if self._counts[kind] <= self.limit:
            self._messages.append(f"{self.source}: {message}")

    def count(self, kind: str | None = None) -> int:
        """Warnings of one kind, or of every kind."""
        return self._counts[kind] if kind is not None else sum(self._counts.values())

    def messages(self) -> list[str]:
        out = list(self._messages)
        for kind in self._order:
            extra = self._counts[kind] - self.limit
            if extra > 0:
                out.append(f"{self.source}: ... and {extra} more warnings of kind {kind!r}")
        return out
