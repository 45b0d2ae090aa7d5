"""An actuator fault estimated and detected by the sliding observer with the fault parameter.

The sliding paper's abstract claims an "adaptively updated parameter term ... to obtain
useful information despite fault detection": Marino and Tomei's filtered transformation
with the estimate ``pi_hat`` (:mod:`adaptctl.components.fault_observer`, docs/sliding.md).
Its theory needs the class (5), ``zeta' = A_c zeta + psi_o(y, u) + Psi(y, u) pi``. The
paper's robot is not in it (its Remark 2.1: ``psi_o`` depends on the unmeasured ``z_3``;
docs/sliding.md measures what that does), so this scenario is a plant that is: the
frictionless pendulum with a torque input [G],

    q'' = -a sin q + b (1 + pi(t)) u,   y = q,   a = 9.81, b = 2,

whose ``L_f^2 h = -a sin y`` depends on ``y`` only and whose ``L_g L_f h = b`` is a
constant: ``Psi(y, u) = [0, b u]``. The fault is a loss of actuator effectiveness, ``pi``
from 0 to ``-0.2`` at 5 s [G] (``--set fault=5:-0.2``; ``--set fault=none`` for none).

The observer and controller are the paper's (17)/(32) and (33)-(37) with ``n = 2``,
``rho = 2``: ``b = s + 1``, ``sigma = 10``, ``Theta`` from ``(s + 50)`` with ``theta_1 = 1``,
``xi = 10``, ``eta(0) = -50``, ``k_o = 1000``, ``k_c = 10``, ``phi = 10`` [G], on the exact
model (``--set uncertainty=...`` perturbs the true ``a, b``). ``pi_hat`` adapts with
``gamma_pi = 1000`` on the box ``[-0.5, 0.5]``.

Detection [G]: from ``detect_arm = 2 s`` (after the observer's transient) the detector
compares ``pi_hat(t)`` with ``pi_hat(detect_arm)``; the fault is detected at the first save
time where they differ by more than ``detect_threshold = 0.15``: 1.3 times the largest
drift the Fig. 2 noise causes without a fault (0.115 over the 50 seeds of the no-fault
Monte Carlo in docs/sliding.md).

``summary.json`` gets ``pi_true`` (the fault at the end), ``pi_hat_final``, ``fault_time``
(the onset, ``null`` without a fault), ``fault_detected_at`` (``null`` if never),
``detection_delay`` (``null`` unless detected at or after the onset),
``false_alarm`` (detected before the onset, or with no fault) and the detector's settings.
"""

from __future__ import annotations

import math

import numpy as np

from adaptctl.components import SinusoidReference
from adaptctl.components.fault import ActuatorFault
from adaptctl.components.noise import MeasurementNoise
from adaptctl.errors import ParameterError
from adaptctl.loops.sliding import SlidingDesign, SlidingLoop
from adaptctl.scenarios.base import Param, Scenario, Setup, integrator_params, solver_options
from adaptctl.scenarios.figures import finish

CITATION = ("adaptive gain smooth sliding observer-controller for SISO nonlinear affine "
            "systems (conference paper), eqs. (5)-(10), (17)-(37); R. Marino and P. Tomei, "
            "IEEE TAC 37(8), 1992 (filtered transformations); plant and fault chosen here "
            "(docs/sliding.md)")

TRUE = {"a": 9.81, "b": 2.0}


def _fault_text(value: str) -> str:
    if value.strip().lower() in ("none", "0", ""):
        return "none"
    f = ActuatorFault.from_text(value)
    return ",".join(f"{t:g}:{lv:g}" for t, lv in zip(f.schedule.times, f.schedule.levels))


PARAMS = (
    Param("fault", "5:-0.2", "the fault schedule TIME:PI pairs, u -> (1 + pi) u from TIME on "
          "(none: no fault)", "G", text=_fault_text),
    Param("gamma_pi", 1000.0, "adaptation gain of pi_hat (Marino-Tomei law)", "G", lo=0.0,
          hi=1e9),
    Param("pi_lo", -0.5, "the box known to hold pi: lower end", "G", lo=-0.99, hi=0.0),
    Param("pi_hi", 0.5, "the box known to hold pi: upper end", "G", lo=0.0, hi=10.0),
    Param("detect_threshold", 0.15, "|pi_hat(t) - pi_hat(detect_arm)| that declares a fault",
          "G", positive=True, hi=10.0),
    Param("detect_arm", 2.0, "the detector's start [s] (after the observer's transient)", "G",
          lo=0.0, hi=1e6),
    Param("k_o", 1000.0, "observer tanh slope k_o", "G", positive=True, hi=1e7),
    Param("k_c", 10.0, "controller tanh slope k_c (Remark 4.1: k_o > k_c)", "G",
          positive=True, hi=1e7),
    Param("uncertainty", 0.0, "relative change of the true a and b (the model keeps 9.81, 2)",
          "G", lo=-0.5, hi=0.5),
    Param("noise_std", 0.0, "std of the Gaussian noise on y [rad] (Fig. 2: 1e-3)", "G",
          lo=0.0, hi=1.0),
    Param("noise_rate", 1000.0, "noise samples per second (held)", "G", positive=True, hi=1e6),
    Param("seed", 1.0, "noise seed", "G", lo=0.0, hi=2**31 - 1, integer=True),
    Param("T", 10.0, "horizon [s]", "G", positive=True, hi=1e6),
    Param("dt_save", 1e-3, "save interval [s]", "G", lo=1e-6, hi=1e6),
    *integrator_params(1e-7, 1e-9, "as the paper's Fig. 2 set-up (docs/sliding.md)",
                       method="dopri5"),
)


def _model():
    from adaptctl.symbolic.affine import AffineModel

    return AffineModel(["q", "dq"], f=["dq", "-a*sin(q)"], g=["0", "b"], h="q",
                       params=dict(TRUE), description="frictionless pendulum, torque input")


def build_loop(v: dict) -> SlidingLoop:
    """The loop for resolved scenario values ``v``."""
    true = {k: x * (1.0 + v["uncertainty"]) for k, x in TRUE.items()}
    d = SlidingDesign(k_o=v["k_o"], k_c=v["k_c"], fault_observer=True,
                      gamma_pi=v["gamma_pi"], pi_box=(v["pi_lo"], v["pi_hi"]))
    ref = SinusoidReference(amplitude=1.0, frequency=2.0, phase=math.pi / 2, offset=1.0)
    fault = None if v["fault"] == "none" else ActuatorFault.from_text(v["fault"])
    noise = MeasurementNoise(std=v["noise_std"], rate=v["noise_rate"], seed=int(v["seed"]))
    return SlidingLoop(_model(), ref, d, true_params=true, nominal_params=dict(TRUE),
                       noise=noise, fault=fault)


def _build(values: dict, feedback: str) -> Setup:
    if feedback != "output":
        raise ParameterError("the sliding observer-controller runs in output feedback only",
                             hint="leave --feedback output")
    v = dict(values)
    if not v["pi_lo"] < v["pi_hi"]:
        raise ParameterError(f"the fault box [{v['pi_lo']:g}, {v['pi_hi']:g}] is empty",
                             hint="give pi_lo < pi_hi")
    loop = build_loop(v)
    fault = loop.fault
    info = {"rho": loop.rho, "Gamma": loop.Gamma.tolist(), "Theta": loop.Theta.tolist(),
            "fault": v["fault"], "fault_time": None if fault is None or
            not math.isfinite(fault.onset) else fault.onset,
            "detect_threshold": v["detect_threshold"], "detect_arm": v["detect_arm"]}
    return Setup(loop=loop, t_final=v["T"], dt_save=v["dt_save"],
                 options=solver_options(v, None), theta_true={}, design=info)


def detection(t: np.ndarray, pi_hat: np.ndarray, arm: float, threshold: float,
              onset: float | None) -> dict:
    """The detector of the module docstring on a recorded ``pi_hat``.

    Parameters
    ----------
    t, pi_hat : ndarray, shape (N,)
        NaN after an early stop (those samples are not looked at).
    arm, threshold : float
    onset : float or None
        The fault's onset (None: no fault).

    Returns
    -------
    dict
        ``fault_detected_at``, ``detection_delay``, ``false_alarm`` and ``pi_hat_armed``.
    """
    ok = np.isfinite(pi_hat) & (t >= arm)
    if not ok.any():
        return {"fault_detected_at": None, "detection_delay": None, "false_alarm": False,
                "pi_hat_armed": None}
    i0 = int(np.argmax(ok))
    ref = float(pi_hat[i0])
    hit = ok & (np.abs(pi_hat - ref) > threshold)
    at = float(t[int(np.argmax(hit))]) if hit.any() else None
    false = at is not None and (onset is None or at < onset)
    delay = at - onset if at is not None and onset is not None and at >= onset else None
    return {"fault_detected_at": at, "detection_delay": delay, "false_alarm": bool(false),
            "pi_hat_armed": ref}


def metrics(res, setup, values) -> dict:
    t = res.t
    ph = res.signal("pi_hat")
    d = setup.design
    out = {"pi_true": float(res.signal("pi_true")[-1]) if "pi_true" in res.signal_names else 0.0,
           "pi_hat_final": float(ph[np.isfinite(ph)][-1]) if np.isfinite(ph).any() else None,
           "fault_time": d["fault_time"], "detect_threshold": d["detect_threshold"],
           "detect_arm": d["detect_arm"]}
    out.update(detection(t, ph, d["detect_arm"], d["detect_threshold"], d["fault_time"]))
    return out


#: the sweep columns: the detector on each run (NaN where it never fires)
DETECTION_COLUMNS = ("fault_detected_at", "detection_delay", "false_alarm", "pi_hat_final")


def sweep_metrics(values):
    """The detector's numbers as sweep columns (each run records ``pi_hat``)."""
    from adaptctl.analysis.metrics import TrajectoryMetrics

    fault = None if values["fault"] == "none" else ActuatorFault.from_text(values["fault"])
    onset = None if fault is None or not math.isfinite(fault.onset) else fault.onset

    def compute(point, t, traj, row):
        ph = traj["pi_hat"]
        d = detection(t, ph, float(point.get("detect_arm", values["detect_arm"])),
                      float(point.get("detect_threshold", values["detect_threshold"])), onset)
        fin = ph[np.isfinite(ph)]
        nan = math.nan
        return {"fault_detected_at": nan if d["fault_detected_at"] is None
                else d["fault_detected_at"],
                "detection_delay": nan if d["detection_delay"] is None else d["detection_delay"],
                "false_alarm": float(d["false_alarm"]),
                "pi_hat_final": float(fin[-1]) if fin.size else nan}

    return TrajectoryMetrics(columns=DETECTION_COLUMNS, record=("pi_hat",), compute=compute,
                             spec={"detection": {"arm_s": values["detect_arm"],
                                                 "threshold": values["detect_threshold"],
                                                 "onset": onset}})


def _figure(res, setup, values):
    import matplotlib.pyplot as plt

    t = res.t
    d = setup.design
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5), constrained_layout=True)
    ax[0, 0].plot(t, res.signal("y"), label="y = q")
    ax[0, 0].plot(t, res.signal("yr"), "--", label="y_r = 1 + cos 2t")
    ax[0, 0].set(title="output and reference", ylabel="q, y_r [rad]")
    ax[0, 0].legend()
    ax[0, 1].plot(t, res.tracking_error)
    ax[0, 1].set(title="tracking error y - y_r", ylabel="e [rad]")
    ax[1, 0].plot(t, res.signal("u"))
    ax[1, 0].set(title="u (commanded torque)", ylabel="u [N m]")
    ph = res.signal("pi_hat")
    ax[1, 1].plot(t, ph, label="pi_hat")
    if "pi_true" in res.signal_names:
        ax[1, 1].plot(t, res.signal("pi_true"), "k--", label="pi (the fault)")
    m = detection(t, ph, d["detect_arm"], d["detect_threshold"], d["fault_time"])
    if m["pi_hat_armed"] is not None:
        for s in (-1, 1):
            ax[1, 1].axhline(m["pi_hat_armed"] + s * d["detect_threshold"], color="C3", ls=":",
                             lw=1, label="detection threshold" if s > 0 else None)
    if m["fault_detected_at"] is not None:
        ax[1, 1].axvline(m["fault_detected_at"], color="C3", lw=1,
                         label=f"detected at {m['fault_detected_at']:.3f} s")
    ax[1, 1].set(title="fault estimate (Marino-Tomei law)", ylabel="pi [-]")
    ax[1, 1].legend(fontsize=8)
    return finish(fig, ax.flat, setup, values,
                  "Pendulum, sliding observer-controller with the fault estimate pi_hat")


FAULT_SCENARIO = Scenario(
    name="sliding-pendulum-fault",
    summary="sliding observer with the fault parameter (Marino-Tomei): a pendulum whose "
            "actuator loses 20 % at 5 s; the fault estimated and detected",
    citation=CITATION, params=PARAMS, builder=_build, figure=_figure, metrics=metrics,
    sweep_metrics=sweep_metrics, observer_family=False, sampled_data=False,
    loop_names={"k_o": "observer.k_o", "k_c": "controller.k_c",
                "gamma_pi": "observer.gamma_pi"})

__all__ = ["DETECTION_COLUMNS", "FAULT_SCENARIO", "build_loop", "detection", "metrics"]
