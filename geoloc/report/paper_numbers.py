"""The paper's own numbers, to print beside ours: its tables, values its text implies, the authors' stored results.

Every value carries its source, and the report marks each kind:
- ``table``: printed in one of the paper's tables (``paper-ground-to-2.5d-map-matching.tex``);
- ``text``: derived from a gain the paper's text states, e.g. ES at Hudson River = DGCNN* 67.70 - 19.08;
  the chain of each is in ``DERIVATIONS``;
- ``stored``: the authors' stored results (FACTS.md, "Numbers recovered from the authors' stored results").

``PAPER[sweep][metric][row][column]``: ``sweep`` is a sweep file's ``report.paper`` key, ``metric`` one
of ``recall@1`` (%), ``route@10`` (%), ``params``, ``time_ms``, ``memory_mb``, ``size_mb``, ``row`` the
``paper_row`` of the experiment file, and ``column`` an area code (``HR``, ``WS``, ``US``), a number of
points (the sampling table, all at Union Square), or ``-`` for a value that has no area.
"""

from __future__ import annotations

from dataclasses import dataclass

# The paper's three test areas and ours that stand for them (the synthetic world's and the release's).
PAPER_AREAS = {"HR": "Hudson River", "WS": "Wall Street", "US": "Union Square"}
AREA_CODE = {
    "test_riverside": "HR", "test_irregular": "WS", "test_grid": "US",
    "hudsonriver5kU": "HR", "wallstreet5kU": "WS", "unionsquare5kU": "US",
}
# The paper's column order (Hudson River, Wall Street, Union Square), by our names.
AREA_ORDER = ("test_riverside", "test_irregular", "test_grid", "hudsonriver5kU", "wallstreet5kU", "unionsquare5kU")
SOURCES = {
    "table": "as printed in the paper's table",
    "text": "derived from a gain stated in the paper's text (geoloc/report/paper_numbers.py says how)",
    "stored": "the authors' stored results (FACTS.md)",
}
MARKS = {"table": "", "text": "†", "stored": "‡"}


@dataclass(frozen=True)
class PaperValue:
    """One of the paper's numbers and where it comes from (``table``, ``text`` or ``stored``)."""

    value: float
    source: str = "table"

    def formatted(self, digits: int = 2) -> str:
        text = f"{self.value:,.0f}" if self.value >= 10_000 else f"{self.value:.{digits}f}"
        return f"{text}{MARKS[self.source]}"


def _areas(hr: float | None, ws: float | None, us: float | None, source: str = "table") -> dict[str, PaperValue]:
    """Values in the paper's column order (Hudson River, Wall Street, Union Square); None = not given."""
    return {code: PaperValue(v, source) for code, v in zip(("HR", "WS", "US"), (hr, ws, us), strict=True)
            if v is not None}


T, X, S = "table", "text", "stored"
# Derived values (source "text"), in the order they are derived:
DERIVATIONS = {
    "ES": "Pixel-to-Point* (DGCNN*) 67.70 / 60.66 / 82.96 minus the gains the text gives DGCNN over ES "
          "(19.08 / 18.24 / 26.9); Union Square 56.06 is also Table model_efficiency's ES",
    "SAFA": "ES plus the gains of SAFA over flattening (6.58 at Wall Street, 8.98 at Union Square)",
    "SAFA-Pol": "Pixel-to-Point* minus its gains over SAFA-Pol (2.86 / 2.68 / 6.58), equal to SAFA plus the "
                "polar transform's gains (8.98, 11.34); Union Square 76.38 is also Table model_efficiency's",
    "SAFA*": "SAFA minus the gains of ASAM over Adam (14.22 at Wall Street, 18.46 at Union Square)",
    "SAFA-Pol*": "SAFA-Pol minus the gains of ASAM over Adam (11.8 at Wall Street, 16.2 at Union Square)",
    "4": "all categories (67.70 / 60.66 / 82.96) minus the degradation of buildings only (10.08 at Wall "
         "Street, 2.38 at Union Square)",
}
_ES = {"HR": PaperValue(48.62, X), "WS": PaperValue(42.42, X), "US": PaperValue(56.06, T)}
_SAFA = _areas(None, 49.00, 65.04, X)
_SAFA_POL = {"HR": PaperValue(64.84, X), "WS": PaperValue(57.98, X), "US": PaperValue(76.38, T)}
_P2P_STAR = _areas(67.70, 60.66, 82.96)

PAPER: dict[str, dict[str, dict[str, dict[str, PaperValue]]]] = {
    "fusion": {"recall@1": {
        "Concatenate": _areas(63.38, 56.98, 74.10),
        "Add": _areas(64.08, 56.26, 76.54),
        "Point-to-Pixel": _areas(64.82, 57.32, 76.58),
        "Pixel-to-Point": _areas(66.96, 60.00, 81.50),
        "Point-to-Pixel*": _areas(65.80, 58.20, 79.64),
        "Pixel-to-Point*": _P2P_STAR,
    }},
    "sampling": {"recall@1": {
        "Farthest Point Sampling": {"256": PaperValue(73.58), "512": PaperValue(81.12), "1024": PaperValue(82.96),
                                    "2048": PaperValue(83.66)},
        "Random Point Sampling": {"256": PaperValue(49.72), "512": PaperValue(67.50), "1024": PaperValue(77.10),
                                  "2048": PaperValue(80.70)},
    }},
    "encoders": {
        "params": {
            "Pointnet": {"-": PaperValue(283456)}, "Pointnet++": {"-": PaperValue(1335104)},
            "PT": {"-": PaperValue(7462464)}, "DGCNN": {"-": PaperValue(1144192)},
            "Pointnet*": {"-": PaperValue(2907456)},
            # the table's DGCNN* count includes the semantic-label code (3,768,192 with xyz only, FACTS.md)
            "DGCNN*": {"-": PaperValue(3768648)},
        },
        "recall@1": {
            "Pointnet": _areas(63.60, 57.36, 75.22),
            "Pointnet++": _areas(64.32, 57.02, 76.08),
            "PT": _areas(64.02, 58.56, 77.26),
            "DGCNN": _areas(64.08, 56.26, 76.54),
            "Pointnet*": _areas(65.38, 57.76, 78.72),
            "DGCNN*": _P2P_STAR,
        },
    },
    "embedding_dim": {"recall@1": {
        "16": _areas(47.54, 42.98, 63.68),
        "32": _areas(59.68, 53.88, 77.30),
        "64": _areas(65.46, 58.80, 81.84),
        "128": _P2P_STAR,
        "4096": _areas(68.28, 61.26, 83.10),
    }},
    "semantic_label": {"recall@1": {
        "without semantic labels": _P2P_STAR,
        "with semantic labels": _areas(68.72, 60.88, 83.34),
    }},
    "complexity": {
        "recall@1": {"ES": {"US": PaperValue(56.06)}, "SAFA-Pol": {"US": PaperValue(76.38)},
                     "Ours-concat": {"US": PaperValue(74.10)}, "Ours-add": {"US": PaperValue(76.54)},
                     "Ours-3to2": {"US": PaperValue(79.64)}, "Ours-2to3": {"US": PaperValue(82.96)}},
        "time_ms": {"ES": {"-": PaperValue(2.37)}, "SAFA-Pol": {"-": PaperValue(2.66)},
                    "Ours-concat": {"-": PaperValue(4.45)}, "Ours-add": {"-": PaperValue(4.35)},
                    "Ours-3to2": {"-": PaperValue(5.01)}, "Ours-2to3": {"-": PaperValue(5.62)}},
        "memory_mb": {"ES": {"-": PaperValue(53.20)}, "SAFA-Pol": {"-": PaperValue(33.20)},
                      "Ours-concat": {"-": PaperValue(94.94)}, "Ours-add": {"-": PaperValue(89.61)},
                      "Ours-3to2": {"-": PaperValue(89.34)}, "Ours-2to3": {"-": PaperValue(88.81)}},
        "size_mb": {"ES": {"-": PaperValue(378.73)}, "SAFA-Pol": {"-": PaperValue(131.40)},
                    "Ours-concat": {"-": PaperValue(263.58)}, "Ours-add": {"-": PaperValue(199.58)},
                    "Ours-3to2": {"-": PaperValue(171.21)}, "Ours-2to3": {"-": PaperValue(164.93)}},
    },
    "points": {
        "recall@1": {"2048": {"US": PaperValue(83.66)}, "1024": {"US": PaperValue(82.96)},
                     "512": {"US": PaperValue(81.12)}, "256": {"US": PaperValue(73.58)}},
        "time_ms": {"2048": {"-": PaperValue(14.69)}, "1024": {"-": PaperValue(5.62)},
                    "512": {"-": PaperValue(3.56)}, "256": {"-": PaperValue(2.95)}},
        "memory_mb": {"2048": {"-": PaperValue(301.65)}, "1024": {"-": PaperValue(88.81)},
                      "512": {"-": PaperValue(36.61)}, "256": {"-": PaperValue(36.10)}},
    },
    "single_vs_multi": {
        "recall@1": {"ES": _ES, "Ours (PointNet*)": _areas(65.38, 57.76, 78.72), "Ours (DGCNN*)": _P2P_STAR},
        # FACTS.md: DGCNN pixel-to-point vs the stored "2-D only" model (the retrained ES, "2d"), 50 % culling
        "route@10": {"ES": _areas(87.2, 87.2, 89.0, S), "Ours (DGCNN*)": _areas(91.4, 93.8, 96.8, S)},
    },
    "aggregation_polar": {"recall@1": {"ES": _ES, "SAFA": _SAFA, "SAFA-Pol": _SAFA_POL}},
    "optimizer": {"recall@1": {
        "SAFA*": _areas(None, 34.78, 46.58, X), "SAFA": _SAFA,
        "SAFA-Pol*": _areas(None, 46.18, 60.18, X), "SAFA-Pol": _SAFA_POL,
    }},
    "categories": {"recall@1": {"4": _areas(None, 50.58, 80.58, X), "all": _P2P_STAR}},
    "culling": {},
}


def paper_value(sweep: str | None, metric: str, row: str, column: str) -> PaperValue | None:
    """The paper's value for ``row`` in ``column`` (an area code, a point count or ``-``), if it has one."""
    return PAPER.get(sweep or "", {}).get(metric, {}).get(row, {}).get(column)


def has_paper_values(sweep: str | None, metric: str) -> bool:
    return bool(PAPER.get(sweep or "", {}).get(metric))
