"""What every scenario figure shares: time axes in seconds, a y label with its unit on every
panel, and a title that says how the run was made (feedback mode, sampling, noise,
disturbance), so that a figure read alone, in a paper or a report, says what it shows."""

from __future__ import annotations

import math


def _loop_value(setup, name: str) -> float | None:
    """The value of loop parameter ``name`` in this set-up's run (None if the loop has none)."""
    eng = getattr(setup.loop, "engine", setup.loop)
    if name not in eng.param_names:
        return None
    p = setup.params if setup.params is not None else eng.param_vector()
    return float(p[eng.param_index(name)])


def mode(setup, values) -> str:
    """The run's mode in words: ``"output feedback; sampled, Ts = 0.001 s; noise std
    0.001 held at 1000 /s; disturbance d = 0.5"`` (the parts that apply)."""
    parts = [f"{setup.design.get('feedback', 'output')} feedback"]
    Ts = values.get("Ts", 0.0) or 0.0
    if Ts > 0:
        obs = setup.design.get("sampling", {}).get("observer", "")
        parts.append(f"sampled, Ts = {Ts:g} s"
                     + (", continuous observer" if obs.startswith("continuous") else ""))
    std = _loop_value(setup, "noise.std")
    bound = _loop_value(setup, "noise.bound")
    if std is None:  # the sliding scenarios name it as a scenario parameter
        std = values.get("noise_std")
    if (std or 0) > 0 or (bound or 0) > 0:
        rate = _loop_value(setup, "noise.rate")
        what = f"std {std:g}" if (std or 0) > 0 else f"bound {bound:g}"
        parts.append(f"noise {what}" + (f" held at {rate:g} /s" if rate else ""))
    d = _loop_value(setup, "disturbance.gain")
    if d is not None and d != 0 and math.isfinite(d):
        parts.append(f"disturbance d = {d:g}")
    return "; ".join(parts)


def finish(fig, axes, setup, values, title: str):
    """Time axes in seconds where a panel has no x label, and the title with the run's mode
    (:func:`mode`) on a second line. Returns ``fig``."""
    for ax in axes:
        if not ax.get_xlabel():
            ax.set_xlabel("t [s]")
    fig.suptitle(f"{title}\n({mode(setup, values)})")
    return fig
