"""Figure and table of docs/validation/helios_trim.md: the Helios-like flying wing's trim over payload.

Run from the project root: ``python docs/figures/make_helios_figures.py`` (about half a minute).
Writes helios_trim.png and prints the trim table (markdown).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.validation import HELIOS_TRIM_FLEXIBLE, HELIOS_TRIM_RIGID, helios_trims  # noqa: E402

HERE = Path(__file__).resolve().parent


def main():
    payloads = np.arange(0.0, 501.0, 50.0)
    rigid = helios_trims(payloads, flexible=False)
    flexible = helios_trims(payloads, flexible=True)
    print("| payload (lb) | rigid α (°) | paper | flexible α (°) | paper | flexible flap (°) | tip rise (m) "
          "| tip dihedral (°) |")
    print("|---|---|---|---|---|---|---|---|")
    shapes = []
    for (p, rt, _), (_, ft, wing) in zip(rigid, flexible):
        pos = wing.positions
        tip = pos[np.argmax(pos[:, 1])]
        dihedral = np.degrees(np.arctan2(tip[2] - pos[0, 2], tip[1] - pos[0, 1]))
        shapes.append((p, pos))
        print(f"| {p:.0f} | {np.degrees(rt.alpha):.3f} | {np.interp(p, *HELIOS_TRIM_RIGID):.3f} "
              f"| {np.degrees(ft.alpha):.3f} | {np.interp(p, *HELIOS_TRIM_FLEXIBLE):.3f} "
              f"| {np.degrees(ft.elevator):.3f} | {wing.tip_displacement[2]:.3f} | {dihedral:.2f} |")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    ax.plot(payloads, [np.degrees(t.alpha) for _, t, _ in flexible], "o-", label="flexible (ours)")
    ax.plot(payloads, [np.degrees(t.alpha) for _, t, _ in rigid], "s-", label="rigid (ours)")
    ax.plot(*HELIOS_TRIM_FLEXIBLE, "k--", label="flexible, Patil & Hodges 2006")
    ax.plot(*HELIOS_TRIM_RIGID, "k:", label="rigid, Patil & Hodges 2006")
    ax.set_xlabel("payload (lb)")
    ax.set_ylabel("root angle of attack (deg)")
    ax.set_title("Helios trim at 40 ft/s, sea level")
    ax.legend()
    ax.grid(alpha=0.3)
    for p, pos in shapes[::2]:
        order = np.argsort(pos[:, 1])
        bx.plot(pos[order, 1], pos[order, 2], label=f"{p:.0f} lb")
    bx.set_xlabel("span y (m)")
    bx.set_ylabel("z (m)")
    bx.set_title("trimmed right wing")
    bx.set_aspect("equal")
    bx.legend(fontsize=8)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "helios_trim.png", dpi=120)


if __name__ == "__main__":
    main()
