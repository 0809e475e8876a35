"""What the thesis reports in chapter 5 (for the side-by-side tables of docs/results.md).

Only Table 5.3 survived the PDF extraction, partly; the rest is the text of §5.2–5.5.
Worst case over the channels; absolute error presumably in degrees.
"""
from __future__ import annotations

# scenario -> scheme -> {metric: value or None when not legible}
THESIS_TABLES: dict[int, dict[int, dict[str, float | None]]] = {
    1: {  # text of §5.2: worst settling ~5 s, ~6 s, ~7 s
        1: {"settling_s": 5.0, "overshoot_pct": None, "max_abs_err": None, "rel_err_pct": None},
        2: {"settling_s": 6.0, "overshoot_pct": None, "max_abs_err": None, "rel_err_pct": None},
        3: {"settling_s": 7.0, "overshoot_pct": None, "max_abs_err": None, "rel_err_pct": None},
    },
    2: {  # §5.3: ~5 s, ~4 s, ~5 s; scheme 3 relative error ~7 % (pitch), ~2 deg (roll)
        1: {"settling_s": 5.0, "overshoot_pct": None, "max_abs_err": None, "rel_err_pct": None},
        2: {"settling_s": 4.0, "overshoot_pct": None, "max_abs_err": None, "rel_err_pct": None},
        3: {"settling_s": 5.0, "overshoot_pct": None, "max_abs_err": None, "rel_err_pct": 7.0},
    },
    3: {  # Table 5.3 (partly legible) and §5.4: scheme 2 ~20 deg pitch error, scheme 3 ~9-10 deg
        1: {"settling_s": 5.9, "overshoot_pct": 144.0, "max_abs_err": 14.41, "rel_err_pct": 3.5},
        2: {"settling_s": 3.9, "overshoot_pct": 146.0, "max_abs_err": 20.0, "rel_err_pct": None},
        3: {"settling_s": 6.3, "overshoot_pct": None, "max_abs_err": 10.0, "rel_err_pct": None},
    },
}

# periodic error after settling that the thesis describes (deg): the goal is 3x better
THESIS_PERIODIC_ERR_DEG: dict[tuple[int, int], float] = {(3, 2): 20.0, (3, 3): 10.0}
