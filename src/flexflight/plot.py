"""``flexflight plot HISTORY.csv [OTHER.csv ...] --out fig.png``: the quantities a loads engineer looks at first in
a run's time history (docs/scenario-format.md), several runs overlaid (a flexible run and its rigid twin).

Six panels: tip deflection, root bending moment, load factor, angle of attack and altitude against time, and the
right wing's lift per unit span over its strips at the instant of each run's peak root bending moment (marked with
a dot on the moment panel). A rigid run (``--rigid``, JSBSim alone) computes no wing: its history has no lift
columns and zeros for the tip and the moment, so it is drawn in the load factor, α and altitude panels only (the
figure says so). ``flexflight run --plot fig.png`` draws the run's own history when it ends.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexflight.errors import InputError
from flexflight.outputs import write_atomic

#: the columns every panel reads (the history's own names, SI units, radians)
REQUIRED = ("t", "altitude", "alpha", "load_factor", "tip", "root_moment")
#: the time panels: (column, axis label, factor from the history's unit)
PANELS = (("tip", "tip deflection (m)", 1.0),
          ("root_moment", "root bending moment (N m)", 1.0),
          ("load_factor", "load factor n", 1.0),
          ("alpha", "angle of attack α (deg)", 180.0 / math.pi),
          ("altitude", "altitude (m)", 1.0))
#: the columns only a run that computes its wings has (zeros in a rigid run's history)
WING_COLUMNS = ("tip", "root_moment")
#: most histories one figure overlays (the colours stay distinguishable)
MAX_RUNS = 10


@dataclass(frozen=True)
class History:
    """A run's time history as read back from its CSV: the column arrays and the lift columns in strip order."""

    label: str
    source: str
    columns: dict
    lift: np.ndarray  # (steps, strips) in N/m; (steps, 0) when the history has none

    @property
    def wings(self) -> bool:
        """Whether the run computed its wings (a flexible run: lift columns). A rigid run (``--rigid``: JSBSim
        alone) writes zeros for the tip deflection and the root moment, which the figure leaves out."""
        return self.lift.shape[1] > 0

    @property
    def peak(self) -> int:
        """The row of the largest root bending moment (a rigid run's: of the largest load factor)."""
        return int(np.nanargmax(self.columns["root_moment" if self.wings else "load_factor"]))


def read_history(path, label: str | None = None) -> History:
    """The history CSV ``path`` that ``flexflight run`` wrote (a partial one too: its ``#`` line is skipped);
    one InputError naming the file for a missing file, a missing column or a non-numeric value."""
    path = Path(path)
    src = str(path)
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    except OSError as exc:
        raise InputError(src, "<file>", "a readable history CSV (flexflight run --out FILE)",
                         exc.strerror or str(exc)) from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(src, "<file>", "a history CSV (flexflight run --out FILE)", str(exc)) from None
    if not rows:
        raise InputError(src, "<header>", "a history CSV with a header row (flexflight run --out FILE); the file "
                         "is empty")
    head = rows[0]
    missing = [c for c in REQUIRED if c not in head]
    if missing:
        raise InputError(src, "<header>", f"the columns of a flexflight run history ({', '.join(REQUIRED)}); "
                         f"missing: {', '.join(missing)}")
    body = rows[1:]
    if not body:
        raise InputError(src, "<rows>", "at least one row after the header (the run wrote none)")
    try:
        data = np.array([[float(v) for v in r] for r in body])
    except ValueError as exc:
        raise InputError(src, "<rows>", "numbers in every column", str(exc)) from None
    if data.shape[1:] != (len(head),):
        raise InputError(src, "<rows>", f"{len(head)} values in every row, as in the header")
    cols = {k: data[:, i] for i, k in enumerate(head)}
    strips = sorted((int(k[5:]), k) for k in head if k.startswith("lift_") and k[5:].isdigit())
    lift = np.column_stack([cols[k] for _, k in strips]) if strips else np.zeros((len(body), 0))
    return History(label or path.stem, src, cols, lift)


def _labels(paths, labels) -> list[str]:
    if labels is None:
        labels = [Path(p).stem for p in paths]
        if len(set(labels)) < len(labels):  # same stems in other folders: the folder tells them apart
            labels = [str(Path(p)) for p in paths]
    elif len(labels) != len(paths):
        raise InputError("command line", "--label", f"one label per history ({len(paths)})", len(labels))
    return list(labels)


def plot_histories(paths, out, *, labels=None, title: str | None = None, force: bool = False) -> Path:
    """Draw the histories ``paths`` into the PNG ``out`` (see the module's docstring); returns its path.
    An existing ``out`` is replaced only with ``force`` (checked before anything is read)."""
    from flexflight.outputs import check_output

    if not paths:
        raise InputError("command line", "HISTORY", "at least one history CSV")
    if len(paths) > MAX_RUNS:
        raise InputError("command line", "HISTORY", f"at most {MAX_RUNS} histories in one figure", len(paths))
    out = check_output(out, key="--out", force=force)
    if out.suffix.lower() != ".png":
        raise InputError("command line", "--out", "a .png file", str(out))
    histories = [read_history(p, lab) for p, lab in zip(paths, _labels(paths, labels))]
    png = figure_png(histories, title=title)
    return write_atomic(out, png)


def figure_png(histories, *, title: str | None = None) -> bytes:
    """The figure of ``histories`` (History values) as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 7.2))
    panels = list(axes.flat)
    for k, h in enumerate(histories):
        colour = f"C{k}"
        t = h.columns["t"]
        for ax, (col, _, factor) in zip(panels, PANELS):
            if col in WING_COLUMNS and not h.wings:
                continue
            ax.plot(t, h.columns[col] * factor, color=colour, lw=1.4, label=h.label)
        i = h.peak
        if h.wings:
            panels[1].plot(t[i], h.columns["root_moment"][i], "o", color=colour, ms=5)
        if h.lift.shape[1]:
            panels[5].plot(np.arange(h.lift.shape[1]), h.lift[i], "o-", color=colour, ms=3, lw=1.4,
                           label=f"{h.label}, t = {t[i]:.2f} s")
    for ax, (_, name, _) in zip(panels, PANELS):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(name)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(alpha=0.3)
    lift_ax = panels[5]
    lift_ax.set_xlabel("strip (0 = wing root)")
    lift_ax.set_ylabel("lift per unit span (N/m)")
    lift_ax.set_title("right wing at the peak root moment", fontsize=9)
    lift_ax.grid(alpha=0.3)
    if not any(h.lift.shape[1] for h in histories):
        lift_ax.text(0.5, 0.5, "no wing loads in the histories (rigid runs)", ha="center", va="center",
                     transform=lift_ax.transAxes)
    else:
        lift_ax.legend(fontsize=8)
    rigid = [h.label for h in histories if not h.wings]
    if rigid:  # said once, where their curves are missing
        for ax in panels[:2]:
            ax.text(0.02, 0.02, f"not computed with rigid wings: {', '.join(rigid)}", fontsize=7, color="0.35",
                    transform=ax.transAxes)
    panels[2].legend(fontsize=8)
    fig.suptitle(title or " vs ".join(h.label for h in histories), fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=100, format="png")
    plt.close(fig)
    return buf.getvalue()


__all__ = ["History", "MAX_RUNS", "PANELS", "REQUIRED", "figure_png", "plot_histories", "read_history"]
