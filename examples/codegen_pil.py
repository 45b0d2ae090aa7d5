"""From design to board: Khalil's Example 1 as C code, verified in the loop.

1. generate the C controller of Example 1 at Ts = 1 ms (double and float builds);
2. processor-in-the-loop: adaptctl integrates the plant, the compiled C code is the
   controller at every sample; compare its u with adaptctl's own fully discrete run;
3. build the folder with its Makefile and run the host example on the simulator's
   measurements, as a board would see them;
4. draw u of the C controller beside the simulator's, and the float build's difference.

    python3 examples/codegen_pil.py            # writes results/codegen/ and codegen_pil.png

docs/codegen.md explains each step.
"""

import subprocess
from pathlib import Path

import numpy as np

from adaptctl import codegen
from adaptctl.codegen import pil
from adaptctl.sim import simulate

out = Path("results") / "codegen"

# 1. the code: the fully discrete controller (discrete_law=1 is set by generate)
double = codegen.generate("khalil-ex1-unknown", out / "double", {"Ts": "1e-3", "T": "20"})
single = codegen.generate("khalil-ex1-unknown", out / "float", {"Ts": "1e-3", "T": "20"},
                          real="float")
print("wrote", ", ".join(double.files), "in", out / "double", "and", out / "float")

# 2. processor in the loop, both builds, over the whole 20 s horizon
for g in (double, single):
    v = codegen.verify(g)
    print(f"{g.real:6s}: {v.samples} samples, max |u_C - u_sim| = {v.max_abs_du:.3g} "
          f"(relative {v.rel_du:.2g}), max |theta_C - theta_sim| = {v.max_abs_dtheta:.3g}")

# 3. the host example, built by the generated Makefile, fed y(t_k) of the simulator's run
subprocess.run(["make", "-s"], cwd=out / "double", check=True)
setup = double.setup
meas = double.source.partition.measurement
res = simulate(setup.loop.engine, 20.0, options=setup.options, dt_save=1e-3,
               params=setup.params, record=("u", meas))
lines = "".join(f"{float(t)!r} {float(y)!r}\n" for t, y in zip(res.t, res.signal(meas)))
run = subprocess.run([str(out / "double" / "ctrl_example")], input=lines, capture_output=True,
                     text=True, check=True)
u_c = np.array([float(row.split()[1]) for row in run.stdout.splitlines()])
print(f"host example: {u_c.size} samples, max |u - u_sim| = {np.abs(u_c - res.signal('u')).max():.3g}")

# 4. the figure: the closed loop with the float build beside the simulator
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

with __import__("tempfile").TemporaryDirectory() as tmp:
    lib = pil.load(single.source, "ctrl", Path(tmp))
    loop, pv = pil.board_loop(setup.loop.engine, single.source, lib, setup.params)
    board = simulate(loop, 20.0, options=setup.options, dt_save=1e-3, params=pv,
                     record=("u", "y"))
fig, ax = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
ax[0].plot(res.t, res.signal("u"), lw=1.6, label="adaptctl (discrete_law=1)")
ax[0].plot(res.t, u_c, "--", lw=1.0, label="generated C, double (host example)")
ax[0].set_ylabel("u")
ax[0].legend(loc="upper right")
ax[0].set_title("Example 1, Ts = 1 ms: the generated controller against the simulator")
ax[1].semilogy(res.t, np.abs(board.signal("u") - res.signal("u")) + 1e-18, lw=0.8)
ax[1].set_ylabel("|u_float - u_sim|")
ax[1].set_xlabel("t [s]")
fig.tight_layout()
fig.savefig(Path("results") / "codegen_pil.png", dpi=110)
print("wrote", Path("results") / "codegen_pil.png")
