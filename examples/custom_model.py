"""Bring your own plant: Khalil's adaptive output feedback, designed and simulated from Python.

The plant is Example 2 of Khalil's Lecture 4 (slide 36), written from scratch with the
public API: a SymPy model in input-output form, a SymPy plant, the design computed by the
library, the closed loop, a simulation and a figure.

    python3 examples/custom_model.py            # writes results/custom_model.png
"""

from pathlib import Path

import numpy as np

from adaptctl.analysis import khalil_design
from adaptctl.components import (
    CertaintyEquivalenceController,
    HighGainObserver,
    ProjectionLaw,
    SinusoidReference,
)
from adaptctl.design import Box, observer_gains
from adaptctl.loops import KhalilLoop
from adaptctl.sim import simulate
from adaptctl.symbolic import SymbolicIOModel, SymbolicPlant, check_io_form

# 1. what the controller knows: y''' = u + y - y'' + theta * 2 (y y' + y'^2 + y y'') + u'
model = SymbolicIOModel(3, 1, f0="u + y - d2y", f={"theta": "2*(y*dy + dy**2 + y*d2y)"},
                        g0=1.0, g={"theta": 0.0})
print("zero dynamics: zeta' =", model.zero_dynamics())

# 2. the truth, in state form; check that it has the model's input-output form
plant_sym = SymbolicPlant(["xi1", "xi2", "xi3"],
                          {"xi1": "xi2 + theta*xi1**2", "xi2": "u + xi3", "xi3": "-xi3 + xi1"},
                          output="xi1", params={"theta": 1.0})
print("I/O form residual is zero:", check_io_form(plant_sym, model, {"theta": "theta"})["symbolic_zero"])

# 3. the design: every constant computed (slides 9-16), the saturation levels included
omega = Box((0.0,), (2.0,), ("theta",))
report = khalil_design(model.io_model, K=[2, 4, 3], omega=omega, delta=0.1, gamma=10,
                       yr_bounds=[0.1] * 4, c1=2.0, c4=2.4, observer_alpha=(2, 4, 3), eps=0.01)
print(report.to_text())

# 4. the closed loop, with the computed levels, output feedback through a high-gain observer
ctrl = CertaintyEquivalenceController(model.io_model, K=(2, 4, 3), P=report["P"],
                                      S=report["S"], S_phi=(report["S_1"],))
loop = KhalilLoop(plant_sym.plant(3, 1, x0=(1.0, 0.0, 0.0)), SinusoidReference(0.1, 1.0),
                  HighGainObserver(tuple(observer_gains([2, 4, 3])), 0.01), ctrl,
                  ProjectionLaw(omega, 0.1, 10.0, (0.0,)), feedback="output")
res = simulate(loop, 14.0, dt_save=1e-3, method="dopri5")
print(f"{res.message}; final tracking error {res.tracking_error[-1]:.2e}, "
      f"theta_hat = {res.estimates['theta'][-1]:.3f}")

# 5. a figure
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(1, 3, figsize=(13, 3.6), constrained_layout=True)
ax[0].plot(res.t, res.tracking_error)
ax[0].set(title="e = y - y_r", xlabel="t")
ax[1].plot(res.t, res.signal("u"), label="u")
ax[1].plot(res.t, np.clip(res.signal("v"), -20, 20), lw=0.6, label="v = u' (clipped for display)")
ax[1].set(title="control", xlabel="t")
ax[1].legend()
ax[2].plot(res.t, res.estimates["theta"])
ax[2].set(title="theta_hat (true 1)", xlabel="t")
out = Path("results")
out.mkdir(exist_ok=True)
fig.savefig(out / "custom_model.png", dpi=100)
print(f"wrote {out / 'custom_model.png'}")
