"""Sampled-data control: Khalil's Example 1 run by a computer at period Ts.

The controller and the high-gain observer run at the instants k Ts (the observer
discretised by the bilinear transformation, the controller's output held between samples);
the plant, the reference and the adaptive law stay in continuous time
(docs/sampled_data.md). The same loop at three periods, beside the continuous-time one:

    python3 examples/sampled_data.py            # writes results/sampled_data.png
"""

from pathlib import Path

import numpy as np

from adaptctl.scenarios import get
from adaptctl.sim import simulate

# 1. the scenario's continuous-time loop (eps = 0.01), and the same loop sampled: one
#    build and one compile; the period is the loop parameter sampler.Ts
setup, _ = get("khalil-ex1-unknown").build({"T": 20.0})
continuous = setup.loop
sampled = continuous.sampled(1e-3)
print("held between samples:", ", ".join(sampled.engine.discrete_states))

# 2. a converged continuous-time reference, then the sampled loop at three periods
ref = simulate(continuous, 20.0, method="dopri5", rtol=1e-9, atol=1e-12)
runs = {}
for Ts in (1e-3, 5e-3, 2e-2):
    runs[Ts] = simulate(sampled, 20.0, params=sampled.params(**{"sampler.Ts": Ts}))
    dev = np.max(np.abs(runs[Ts].signal("y") - ref.signal("y")))
    last = runs[Ts].t >= 10.0
    rms = np.sqrt(np.mean(runs[Ts].tracking_error[last] ** 2))
    print(f"Ts = {Ts:g} (Ts/eps = {Ts / 0.01:g}): sup |y - y_continuous| = {dev:.2e}, "
          f"rms e over [10, 20] s = {rms:.2e}, c_hat(20) = {runs[Ts].estimates['c'][-1]:.4f}")

# 3. a figure: the held control during the peaking, and the tracking error
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(1, 2, figsize=(12, 4), constrained_layout=True)
m = ref.t <= 0.3
ax[0].plot(ref.t[m], ref.signal("u")[m], "k", lw=1, label="continuous")
for Ts, res in runs.items():
    ax[0].step(res.t[m], res.signal("u")[m], where="post", label=f"Ts = {Ts:g}")
    ax[1].semilogy(res.t, np.abs(res.tracking_error) + 1e-12, lw=0.8, label=f"Ts = {Ts:g}")
ax[1].semilogy(ref.t, np.abs(ref.tracking_error) + 1e-12, "k", lw=0.8, label="continuous")
ax[0].set(title="u during the peaking (held between samples)", xlabel="t [s]")
ax[1].set(title="|e| = |y - y_r|", xlabel="t [s]")
for a in ax:
    a.legend()
out = Path("results")
out.mkdir(exist_ok=True)
fig.savefig(out / "sampled_data.png", dpi=110)
print(f"wrote {out / 'sampled_data.png'}")
