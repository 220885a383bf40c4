"""Plain-text rendering of metric results (Markdown tables) for notebooks and the CLI."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from egoego_lib.eval.metrics import METRIC_INFO


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[object]], floatfmt: str = ".2f") -> str:
    def cell(v: object) -> str:
        return format(v, floatfmt) if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def explain_metrics(values: Mapping[str, float]) -> str:
    """A Markdown table: metric, value, unit, what it measures (keys of :data:`METRIC_INFO`, in its order)."""
    rows = [(k, values[k], *METRIC_INFO[k]) for k in METRIC_INFO if k in values]
    unknown = sorted(set(values) - set(METRIC_INFO))
    if unknown:
        raise KeyError(f"no description for metrics {unknown}; add them to METRIC_INFO")
    return markdown_table(("metric", "value", "unit", "meaning"), rows)
