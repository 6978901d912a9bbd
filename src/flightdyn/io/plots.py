"""Time-history figures (matplotlib, Agg backend: files only, no windows)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .files import atomic_path  # noqa: E402

_DEG = {"rad": ("deg", np.degrees), "rad/s": ("deg/s", np.degrees)}

DEFAULT_PANELS = (("Vt",), ("alpha", "beta", "alpha_nb"), ("p", "q", "r"),
                  ("phi", "theta", "psi"), ("a_x", "a_y", "a_z"), ("h",), ("da", "de", "dr"),
                  ("dT",))


def plot_time_history(result, path: str | Path, panels=DEFAULT_PANELS, title: str | None = None):
    """One PNG, one panel per channel group; angles shown in degrees."""
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.0 * len(panels)), sharex=True)
    for ax, group in zip(np.atleast_1d(axes), panels):
        unit = ""
        for name in group:
            unit = result.unit(name)
            label_unit, conv = _DEG.get(unit, (unit, lambda v: v))
            ax.plot(result.time, conv(result[name]), label=name)
        ax.set_ylabel(_DEG.get(unit, (unit,))[0])
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle(title or result.metadata.get("aircraft", ""))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return Path(path)
