"""Fits the pipeline's trials from Python, as `fesknee pipeline` does from the command line.

    cargo run --release -- pipeline          # writes out/ (the trials, and the CLI's model)
    pip install . matplotlib                 # the Python package (matplotlib is optional)
    python3 examples/fit_pipeline_trials.py [out]

Stage 1 on `out/pendulum-train.csv`, stage 2 on `out/fes-train.csv` with its programme, both
scored on the validation trials; with matplotlib, `out/python-fit.png` shows each validation
trial measured and predicted.
"""

import sys
from pathlib import Path

import fesknee

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
for name in ["pendulum-train", "pendulum-validation", "fes-train", "fes-validation"]:
    if not (out / f"{name}.csv").exists():
        sys.exit(f"{out / name}.csv is missing: run `cargo run --release -- pipeline` first")

pendulum = fesknee.read_trial(out / "pendulum-train.csv")
model = fesknee.fit_passive(pendulum, seed=1)
print(f"stage 1: MSE {model.stage1_mse:.4f} deg² on {len(pendulum)} samples")

fes = fesknee.read_trial(out / "fes-train.csv")
model = fesknee.fit_active(fes, model, stimulation=out / "fes-train-programme.csv")
print(f"stage 2: MSE {model.stage2_mse:.4f} deg²")
model.save(out / "python-model.json")

validation = {
    "pendulum-validation": (fesknee.read_trial(out / "pendulum-validation.csv"), None),
    "fes-validation": (
        fesknee.read_trial(out / "fes-validation.csv"),
        out / "fes-validation-programme.csv",
    ),
}
for name, (trial, programme) in validation.items():
    score = model.validate(trial, stimulation=programme)
    print(f"{name}: MSE {score['mse']:.4f} deg², max error {score['max_error_deg']:.2f}°")

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no figure")
    sys.exit(0)

fig, axes = plt.subplots(2, 1, figsize=(9, 6))
pendulum_valid, _ = validation["pendulum-validation"]
swing = model.simulate(
    release_deg=float(pendulum_valid.angle[0]),
    duration=float(pendulum_valid.time[-1] - pendulum_valid.time[0]),
    rate=100.0,
)
fes_valid, programme = validation["fes-validation"]
driven = model.simulate(
    programme, duration=float(fes_valid.time[-1] - fes_valid.time[0]), rate=100.0
)
for ax, trial, run, title in [
    (axes[0], pendulum_valid, swing, "pendulum test (from its first sample)"),
    (axes[1], fes_valid, driven, "FES trial (from the model's rest)"),
]:
    ax.plot(trial.time - trial.time[0], trial.angle, ".", ms=2, label="measured")
    ax.plot(run["time"], run["angle"], label="model")
    ax.set_title(title)
    ax.set_ylabel("knee angle (deg)")
    ax.legend()
axes[1].set_xlabel("time (s)")
fig.tight_layout()
fig.savefig(out / "python-fit.png", dpi=120)
print(f"wrote {out / 'python-fit.png'}")
