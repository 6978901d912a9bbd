"""Time-history figures (matplotlib, Agg backend: files only, no windows).

Channels are shown in display units (angles in deg by default, or rad; lengths in m or ft;
speeds in m/s, ft/s or kt); the title carries the flight condition and the inputs.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import InputError  # noqa: E402
from ..units import FT, KT  # noqa: E402
from .files import atomic_path  # noqa: E402

DEFAULT_PANELS = (("Vt",), ("alpha", "alpha_nb", "beta"), ("p", "q", "r"),
                  ("phi", "theta", "psi"), ("n_z",), ("a_x", "a_y"), ("h",),
                  ("da", "de", "dr"), ("dT",))

# display unit -> (SI unit it converts, factor from SI)
DISPLAY_UNITS = {"deg": ("rad", math.degrees(1.0)), "rad": ("rad", 1.0),
                 "ft": ("m", 1.0 / FT), "m": ("m", 1.0),
                 "kt": ("m/s", 1.0 / KT), "ft/s": ("m/s", 1.0 / FT), "m/s": ("m/s", 1.0)}
DEFAULT_DISPLAY = ("deg", "m", "m/s")
_LABELS = {"alpha_nb": "alpha at the nose boom", "beta_nb": "beta at the nose boom",
           "n_z": "n_z (load factor)", "dT": "dT (throttle, 0..1)", "mach": "Mach"}
_DASHED = ("alpha_nb", "beta_nb")


def parse_panels(text: str, channels) -> tuple[tuple[str, ...], ...]:
    """``"q,alpha+alpha_nb,n_z"``: panels separated by commas, channels sharing a panel by
    ``+``; every name must be a channel of the result."""
    from ..errors import closest
    panels = tuple(tuple(c.strip() for c in group.split("+") if c.strip())
                   for group in text.split(",") if group.strip())
    for group in panels:
        for name in group:
            if name not in channels:
                raise InputError(f"--plot-channels: no channel '{name}'"
                                 f"{closest(name, channels)}; channels are "
                                 f"{', '.join(channels)}")
    if not panels:
        raise InputError("--plot-channels: give at least one channel, e.g. q,alpha+alpha_nb")
    return panels


def display(units: tuple[str, ...] = DEFAULT_DISPLAY) -> dict[str, tuple[str, float]]:
    """SI unit -> (display unit, factor) for the chosen display units."""
    out = {"rad/s": ("deg/s", math.degrees(1.0))}
    for u in units:
        if u not in DISPLAY_UNITS:
            raise InputError(f"--plot-units: unknown unit '{u}'; use deg or rad, m or ft, "
                             "m/s, ft/s or kt")
        si, factor = DISPLAY_UNITS[u]
        out[si] = (u, factor)
        if si == "rad":
            out["rad/s"] = (f"{u}/s", factor)
    return out


def title_of(result, inputs=(), units: tuple[str, ...] = DEFAULT_DISPLAY) -> str:
    """Aircraft, flight condition and inputs, for a figure title (speed and altitude in the
    display ``units``, the speed in knots too)."""
    meta = result.metadata
    head = meta.get("aircraft", "")
    cond = meta.get("condition")
    if cond:
        conv = display(units)
        (vu, vf), (hu, hf) = conv.get("m/s", ("m/s", 1.0)), conv.get("m", ("m", 1.0))
        knots = "" if vu == "kt" else f" ({cond['speed'] / KT:.4g} kt)"
        text = (f"{cond['kind']} trim, Vt {cond['speed'] * vf:.4g} {vu}{knots},"
                f" h {cond['altitude'] * hf:.5g} {hu}")
        for key, unit in (("gamma", "deg"), ("bank", "deg")):
            if cond.get(key) is not None:
                text += f", {key} {math.degrees(cond[key]):.3g} {unit}"
        if cond.get("turn_rate") is not None:
            text += f", turn rate {math.degrees(cond['turn_rate']):.3g} deg/s"
        head += f": {text}"
    elif meta.get("start"):
        head += f": from an {meta['start']}"
    labels = [signal_label(s) for s in inputs]
    return head + ("\ninputs: " + "; ".join(labels) if labels else "")


def signal_label(sig) -> str:
    """A short description of one input signal."""
    kind = type(sig).__name__
    if kind == "CsvInput":
        return f"CSV {Path(sig.path).name} ({sig.mode}: {', '.join(sig.channels())})"
    channel = getattr(sig, "channel", "")
    amp = getattr(sig, "amp", None)
    size = ("" if amp is None else f" {amp:.3g}" if channel == "dT"
            else f" {math.degrees(amp):.3g} deg")
    name = {"Multistep": "3211" if getattr(sig, "pattern", ()) == (3, -2, 1, -1) else
            "doublet"}.get(kind, kind.lower())
    return f"{name} {channel}{size} at {getattr(sig, 'start', 0.0):.3g} s"


def plot_time_history(result, path: str | Path, panels=DEFAULT_PANELS, title: str | None = None,
                      *, inputs=(), units: tuple[str, ...] = DEFAULT_DISPLAY):
    """One PNG, one panel per channel group, in display ``units``; the title names the
    flight condition and ``inputs`` unless ``title`` is given."""
    fig = time_history_figure(result, panels, title, inputs=inputs, units=units)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return Path(path)


def time_history_figure(result, panels=DEFAULT_PANELS, title: str | None = None, *,
                        inputs=(), units: tuple[str, ...] = DEFAULT_DISPLAY):
    """The figure :func:`plot_time_history` writes (the panels whose channels the result
    has; nose-boom angles dashed beside the CG ones; a unit-less channel without a unit)."""
    conv = display(units)
    panels = [g for g in panels if all(n in result.names for n in g)]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.0 * len(panels) + 0.6),
                             sharex=True, squeeze=False)
    for ax, group in zip(axes[:, 0], panels):
        shown = set()
        for name in group:
            unit, factor = conv.get(result.unit(name), (result.unit(name), 1.0))
            shown.add(unit)
            ax.plot(result.time, factor * result[name], label=_LABELS.get(name, name),
                    linestyle="--" if name in _DASHED else "-")
        units_text = ", ".join(sorted(u for u in shown if u not in ("1", "")))
        ax.set_ylabel(", ".join(group) + (f" [{units_text}]" if units_text else ""),
                      fontsize=8)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title or title_of(result, inputs, units), fontsize=9)
    fig.tight_layout()
    return fig
