"""Plot your own results: run a scenario file, save it, load it back and draw what you want.

    python examples/plot_results.py [scenario.toml]
"""

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from runtime.sim import SimResult, load_scenario, simulate  # noqa: E402
from runtime.sim.figures import write_figures  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
T = float(os.environ.get("NHTRACK_EXAMPLE_T", 8.0))
file = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "scenarios" / "sinusoidal.toml"
out = Path("out/examples/plot_results")
out.mkdir(parents=True, exist_ok=True)

sc = load_scenario(file).replace(integration=dict(t_final=T))
res = simulate(sc)
res.save(out / "run.npz")                      # every channel, exact; .csv works too
back = SimResult.load(out / "run.npz")

fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
a1.plot(back.t, 1000 * back["d"], label="$d$")
a1.plot(back.t, 1000 * back["theta"], label=r"$\theta$ [mrad]")
a1.set_ylabel("$d$ [mm]")
a1.set_ylim(-50, 50)
a1.legend(fontsize=8)
a2.plot(back.t, back["v1"], label="$v_1$")
a2.plot(back.t, back["v1_ref"], "--", label="$v_1^*$")
a2.set_xlabel("time $t$ [s]")
a2.set_ylabel("speed [m/s]")
a2.legend(fontsize=8)
fig.suptitle(f"{sc.name}: my own plot")
fig.tight_layout()
fig.savefig(out / "my_plot.png", dpi=150)
files = write_figures(back, sc.path.path, out, fmt="svg")  # and the standard figures
print(f"{sc.name}: {back.status.value}; wrote {out}/my_plot.png and "
      f"{len(files)} figures as SVG")
