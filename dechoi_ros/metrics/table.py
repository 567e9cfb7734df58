"""Results rows in the layout of the paper's Table 1 (16 columns, plus DIV) and their writers.

Rows hold SI values (metres, fractions); the writers convert distances to centimetres,
the unit the paper reports them in.

Beside the paper's columns (``Column.paper`` False): ``T_s net`` / ``T_e net``, the start and
goal errors of the path-planning network's own last-step x0 estimate (before the conditions
are replaced; the delivered T_s / T_e are 0 by construction, since start and goal are
conditions replaced at every denoising step), ``T_s AG-obj`` / ``T_e AG-obj``, the same for
the action generator's own object-position channels, and ``F1_vtx``, the contact F1 with the
object's mesh vertices only (``F1`` uses the vertices plus area-uniform surface samples).

Plausibility columns (issue 23, :mod:`dechoi_ros.metrics.plausibility`; ``Column.paper`` False) are
extremes over windows, not means, since a one-frame event vanishes in a mean: the largest pelvis step per
window (mean, p95, max over windows, and the share of windows at or under :data:`STEP_TARGET`), peak root and
joint speeds and accelerations as the p99.9 over windows of each window's peak (the GT row's p99.9 is the
reference), frames with the object or the body more than 1 cm under the floor (summed over windows) and the
deepest such point, and the object's peak speed where no hand touches it (p99.9 over windows).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from dechoi_ros.metrics.plausibility import reference_percentile
from dechoi_ros.metrics.sequence import aggregate_sequences
from dechoi_ros.metrics.units import CM_PER_M

#: Largest pelvis step per window that a plausible motion keeps to (m; about 1.15x the GT's worst, 7.0 cm).
STEP_TARGET = 0.08


@dataclass(frozen=True)
class Column:
    """How one metric is shown: header, factor from SI, unit label, better direction."""
    field: str
    header: str
    factor: float
    unit: str
    better: str  # "lower", "higher" or "" (reference, e.g. H_feet close to the GT)
    digits: int
    paper: bool = True  # one of the paper's Table 1 columns (False: our diagnostic columns)

    @property
    def csv_header(self) -> str:
        return self.header.replace(" ", "_") + (f"_{self.unit}" if self.unit else "")


COLUMNS: tuple[Column, ...] = (
    Column("T_s", "T_s", CM_PER_M, "cm", "lower", 2),
    Column("T_e", "T_e", CM_PER_M, "cm", "lower", 2),
    Column("T_s_net", "T_s net", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("T_e_net", "T_e net", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("T_s_ag", "T_s AG-obj", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("T_e_ag", "T_e AG-obj", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("H_feet", "H_feet", CM_PER_M, "cm", "", 2),
    Column("FS", "FS", CM_PER_M, "cm", "lower", 3),  # cm per frame
    Column("C_prec", "C_prec", 1.0, "", "higher", 3),
    Column("C_rec", "C_rec", 1.0, "", "higher", 3),
    Column("F1", "F1", 1.0, "", "higher", 3),
    Column("F1_vtx", "F1_vtx", 1.0, "", "higher", 3, paper=False),
    Column("C_pct", "C_%", 1.0, "", "", 3),
    Column("P_hand", "P_hand", CM_PER_M, "cm", "lower", 3),
    Column("P_body", "P_body", CM_PER_M, "cm", "lower", 3),
    Column("MPJPE", "MPJPE", CM_PER_M, "cm", "lower", 2),
    Column("T_root", "T_root", CM_PER_M, "cm", "lower", 2),
    Column("T_obj", "T_obj", CM_PER_M, "cm", "lower", 2),
    Column("O_obj", "O_obj", 1.0, "", "lower", 3),
    Column("R_prec", "R_prec", 1.0, "", "higher", 3),
    Column("FID", "FID", 1.0, "", "lower", 3),
    Column("DIV", "DIV", 1.0, "", "", 3),
    Column("step_mean", "Step", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("step_p95", "Step p95", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("step_max", "Step max", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("step_ok", "Step<=8cm", 1.0, "", "higher", 3, paper=False),
    Column("v_root", "v_root p99.9", 1.0, "m/s", "", 2, paper=False),
    Column("a_root", "a_root p99.9", 1.0, "m/s2", "", 1, paper=False),
    Column("v_joint", "v_joint p99.9", 1.0, "m/s", "", 2, paper=False),
    Column("a_joint", "a_joint p99.9", 1.0, "m/s2", "", 1, paper=False),
    Column("obj_floor_n", "Obj<floor", 1.0, "frames", "lower", 0, paper=False),
    Column("obj_floor_d", "Obj<floor max", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("body_floor_n", "Body<floor", 1.0, "frames", "lower", 0, paper=False),
    Column("body_floor_d", "Body<floor max", CM_PER_M, "cm", "lower", 2, paper=False),
    Column("v_obj_free", "v_obj free p99.9", CM_PER_M, "cm/frame", "lower", 2, paper=False),
)
#: The plausibility columns (a subset of :data:`COLUMNS`).
PLAUSIBILITY_COLUMNS: tuple[Column, ...] = tuple(c for c in COLUMNS if c.field in {
    "step_mean", "step_p95", "step_max", "step_ok", "v_root", "a_root", "v_joint", "a_joint", "obj_floor_n",
    "obj_floor_d", "body_floor_n", "body_floor_d", "v_obj_free"})
#: Field name of each per-sequence metric key of ``evaluate_sequence``.
_KEY_TO_FIELD = {"C_%": "C_pct"}


@dataclass
class Table1Row:
    """One method's row; SI units (metres, fractions); NaN where not measured."""
    method: str
    T_s: float = math.nan
    T_e: float = math.nan
    T_s_net: float = math.nan   # the path network's own last-step x0 (TG; the CHOIS-style network's object)
    T_e_net: float = math.nan
    T_s_ag: float = math.nan    # the AG's own object-position channels, before replacement
    T_e_ag: float = math.nan
    H_feet: float = math.nan
    FS: float = math.nan
    C_prec: float = math.nan
    C_rec: float = math.nan
    F1: float = math.nan
    F1_vtx: float = math.nan    # contact F1 on the object's mesh vertices only
    C_pct: float = math.nan
    P_hand: float = math.nan
    P_body: float = math.nan
    MPJPE: float = math.nan
    T_root: float = math.nan
    T_obj: float = math.nan
    O_obj: float = math.nan
    R_prec: float = math.nan
    FID: float = math.nan
    DIV: float = math.nan
    step_mean: float = math.nan    # plausibility (see the module docstring)
    step_p95: float = math.nan
    step_max: float = math.nan
    step_ok: float = math.nan
    v_root: float = math.nan
    a_root: float = math.nan
    v_joint: float = math.nan
    a_joint: float = math.nan
    obj_floor_n: float = math.nan
    obj_floor_d: float = math.nan
    body_floor_n: float = math.nan
    body_floor_d: float = math.nan
    v_obj_free: float = math.nan
    num_sequences: int = 0

    @classmethod
    def from_sequences(cls, method: str, per_sequence: list[Mapping[str, float]], *,
                       r_prec: float = math.nan, fid: float = math.nan,
                       div: float = math.nan) -> "Table1Row":
        """Mean of per-sequence metrics (``evaluate_sequence`` dicts) plus the feature metrics."""
        means = aggregate_sequences(per_sequence)
        names = {f.name for f in fields(cls)} - set(_PLAUSIBILITY_FIELDS)
        values = {_KEY_TO_FIELD.get(k, k): v for k, v in means.items() if _KEY_TO_FIELD.get(k, k) in names}
        values.update(plausibility_aggregates(per_sequence))
        return cls(method=method, R_prec=r_prec, FID=fid, DIV=div,
                   num_sequences=len(per_sequence), **values)

    def display_values(self, columns: Sequence[Column] | None = None) -> list[float]:
        """Values in report units (cm for distances), in column order (``columns``: a subset of
        :data:`COLUMNS`; None: all)."""
        return [getattr(self, c.field) * c.factor for c in (COLUMNS if columns is None else columns)]


_PLAUSIBILITY_FIELDS = ("step_mean", "step_p95", "step_max", "step_ok", "v_root", "a_root", "v_joint", "a_joint",
                        "obj_floor_n", "obj_floor_d", "body_floor_n", "body_floor_d", "v_obj_free")


def plausibility_aggregates(per_sequence: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """The plausibility fields of a row from per-sequence ``evaluate_sequence`` dicts (empty when they lack them)."""
    def values(key: str) -> np.ndarray:
        arr = np.asarray([float(s.get(key, math.nan)) for s in per_sequence], dtype=np.float64)
        return arr[np.isfinite(arr)]

    steps = values("step_max")
    if steps.size == 0:
        return {}
    out = {"step_mean": float(steps.mean()), "step_p95": float(np.percentile(steps, 95)),
           "step_max": float(steps.max()), "step_ok": float(np.mean(steps <= STEP_TARGET + 1e-9))}
    for key in ("v_root", "a_root", "v_joint", "a_joint", "v_obj_free"):
        out[key] = reference_percentile(values(key))
    for key in ("obj_floor_n", "body_floor_n"):
        out[key] = float(values(key).sum())
    for key in ("obj_floor_d", "body_floor_d"):
        vals = values(key)
        out[key] = float(vals.max()) if vals.size else math.nan
    return out


def _header(col: Column, unicode_arrows: bool) -> str:
    arrow = {"lower": "↓" if unicode_arrows else "(lower)",
             "higher": "↑" if unicode_arrows else "(higher)"}.get(col.better, "")
    unit = f" [{col.unit}]" if col.unit else ""
    return f"{col.header}{unit}{' ' + arrow if arrow else ''}"


def _fmt(value: float, digits: int) -> str:
    return "-" if value is None or math.isnan(value) else f"{value:.{digits}f}"


#: A column beyond the Table-1 metrics: (Markdown header, CSV header, one value per row, None = not measured),
#: shown with 3 decimals (e.g. the ablations' own-D accuracy).
ExtraColumn = tuple[str, str, Sequence[float | None]]


def format_markdown(rows: Sequence[Table1Row], title: str | None = None,
                    notes: Sequence[str] = (), columns: Sequence[Column] | None = None,
                    extra: Sequence[ExtraColumn] = ()) -> str:
    """A Markdown table of ``rows`` (distances in cm, '-' where not measured); ``columns``: a subset of
    :data:`COLUMNS` to show (None: all); ``extra``: columns after them."""
    columns = COLUMNS if columns is None else tuple(columns)
    head = ["Method", "N"] + [_header(c, True) for c in columns] + [e[0] for e in extra]
    lines = [f"## {title}", ""] if title else []
    lines += ["| " + " | ".join(head) + " |",
              "|" + "|".join(["---"] * 2 + ["---:"] * (len(columns) + len(extra))) + "|"]
    for i, row in enumerate(rows):
        cells = [row.method, str(row.num_sequences)]
        cells += [_fmt(v, c.digits) for v, c in zip(row.display_values(columns), columns)]
        cells += ["-" if e[2][i] is None else format(float(e[2][i]), ".3f") for e in extra]
        lines.append("| " + " | ".join(cells) + " |")
    if notes:
        lines += [""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def write_markdown(rows: Sequence[Table1Row], path: str | Path, title: str | None = None,
                   notes: Sequence[str] = (), columns: Sequence[Column] | None = None,
                   extra: Sequence[ExtraColumn] = ()) -> Path:
    """Write :func:`format_markdown` to ``path`` (parents created) and return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(format_markdown(rows, title, notes, columns, extra), encoding="utf-8")
    return out


def write_csv(rows: Sequence[Table1Row], path: str | Path, columns: Sequence[Column] | None = None,
              extra: Sequence[ExtraColumn] = ()) -> Path:
    """Write rows as CSV with unit-suffixed headers (``T_s_cm``, ``T_s_net_cm``), full precision, empty = NaN;
    ``columns``: a subset of :data:`COLUMNS` (None: all)."""
    columns = COLUMNS if columns is None else tuple(columns)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["method", "num_sequences"] + [c.csv_header for c in columns] + [e[1] for e in extra])
        for i, row in enumerate(rows):
            writer.writerow([row.method, row.num_sequences]
                            + ["" if math.isnan(v) else repr(float(v)) for v in row.display_values(columns)]
                            + ["" if e[2][i] is None else repr(float(e[2][i])) for e in extra])
    return out
