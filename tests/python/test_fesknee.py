"""The Python package against the command line (the same trial and seed give the same model,
bit for bit), against hand-worked cases, and on bad input. Run after `pip install .`:
`python3 -m pytest tests/python` (the CLI is `target/debug/fesknee`, which `cargo test`
builds, or $FESKNEE_CLI)."""

import json
import math
import os
import signal
import struct
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import fesknee

ROOT = Path(__file__).resolve().parents[2]
# The tiny stage-1 budget of the CLI test `fit_validate_and_export_a_passive_model_on_a_tiny_budget`.
TINY = dict(dynamics="rigid", optimizer="cmaes", generations=3, dt=0.002)
TINY_FLAGS = ["--dynamics", "rigid", "--optimizer", "cmaes", "--generations", "3", "--dt", "0.002"]


def cli(*args):
    exe = os.environ.get("FESKNEE_CLI") or str(ROOT / "target" / "debug" / "fesknee")
    assert Path(exe).exists(), f"{exe} is missing: run `cargo test` (or set FESKNEE_CLI) first"
    out = subprocess.run([exe, *map(str, args)], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


def session_file(path, trials, role):
    """A session of the pendulum test, then the FES trial a minute later, both of `role`."""
    path.write_text(
        f"""subject = "S1"
[[trial]]
kind = "pendulum"
role = "{role}"
file = "{trials / 'pendulum.csv'}"
start_s = 0
[[trial]]
name = "fes"
kind = "fes"
role = "{role}"
file = "{trials / 'fes.csv'}"
programme = "{trials / 'fes-programme.csv'}"
start_s = 60
"""
    )
    return path


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    """A 4 s pendulum test and a 10 s FES trial of the truth subject, from the CLI."""
    d = tmp_path_factory.mktemp("trials")
    cli("experiment", "pendulum", "--duration", "4", "--seed", "5", "--out", d / "pendulum.csv")
    programme = d / "programme.csv"
    rows = ["time_s,pulsewidth_us"] + [
        f"{k / 25:.2f},{300 if 1.0 <= k / 25 < 4.0 else 0}" for k in range(250)
    ]
    programme.write_text("\n".join(rows) + "\n")
    cli("experiment", "fes", "--pulsewidth", programme, "--out", d / "fes.csv")
    return d


@pytest.mark.parametrize(
    "args, message",
    [
        (([0, 0.2, 0.1], [1, 2, 3]), "time[2]: 0.1 does not increase (previous 0.2)"),
        (([0, 0.1, 0.2], [1, math.nan, 3]), "angle[1]: NaN is not a finite angle"),
        (([0, 0.1, math.inf], [1, 2, 3]), "time[2]: inf is not a finite time"),
        (([0, 0.1, 0.2], [1, 2]), "angle: 2 samples, time has 3"),
        (([0, 0.1], [1, 2], [0, 600]), "pulsewidth[1]: 600 is outside 0–500 µs"),
        (([0, 0.1], [1, 2], [0]), "pulsewidth: 1 samples, time has 2"),
        (([], []), "time: no samples"),
        ((np.zeros((2, 2)), [1, 2]), "time: not a 1-D array of numbers"),
        ((["a", "b"], [1, 2]), "time: not a 1-D array of numbers"),
    ],
)
def test_bad_arrays_raise_value_error_naming_the_argument(args, message):
    with pytest.raises(ValueError) as e:
        fesknee.Trial(*args)
    assert message in str(e.value)


def test_a_trial_keeps_its_arrays_as_numpy():
    t = fesknee.Trial(np.arange(5) * 0.05, [10, 11, 12, 13, 14], np.array([0, 0, 100, 100, 0]))
    assert len(t) == 5
    assert t.time.dtype == np.float64 and t.time[-1] == pytest.approx(0.2)
    assert list(t.angle) == [10.0, 11.0, 12.0, 13.0, 14.0]
    assert list(t.pulsewidth) == [0.0, 0.0, 100.0, 100.0, 0.0]
    assert fesknee.Trial([0, 1], [0, 0]).pulsewidth is None


def test_read_trial_names_a_missing_file_and_a_bad_option(tmp_path):
    with pytest.raises(OSError, match="missing.csv"):
        fesknee.read_trial(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match="angle_from"):
        fesknee.read_trial(tmp_path / "missing.csv", angle_from="sideways")


def mat_file(path, name, rows):
    """A MATLAB level-5 file holding one double matrix `name` of `rows` (little-endian)."""

    def element(kind, data):
        return struct.pack("<II", kind, len(data)) + data + b"\0" * (-len(data) % 8)

    values = [row[c] for c in range(len(rows[0])) for row in rows]  # column-major
    matrix = (
        element(6, struct.pack("<II", 6, 0))  # array flags: mxDOUBLE_CLASS
        + element(5, struct.pack("<ii", len(rows), len(rows[0])))
        + element(1, name.encode())
        + element(9, struct.pack(f"<{len(values)}d", *values))
    )
    header = b"MATLAB 5.0 MAT-file, written by fesknee's pytest".ljust(116) + b"\0" * 8
    path.write_bytes(header + b"\x00\x01IM" + element(14, matrix))


# A stimulator's log (time s, current mA, pulsewidth µs): its first time logged twice, the
# current off from 103 s with 250 µs still set.
STIM_LOG = [
    [100.0, 0.0, 300.0],
    [100.0, 30.0, 0.0],
    [101.0, 30.0, 200.0],
    [103.0, 0.0, 250.0],
    [105.0, 30.0, 150.0],
    [106.0, 30.0, 0.0],
    [110.0, 30.0, 0.0],
]


def test_read_programme_is_the_cli_import_of_a_stimulator_log(tmp_path):
    mat_file(tmp_path / "log.mat", "stim", STIM_LOG)
    time, pulsewidth = fesknee.read_programme(
        tmp_path / "log.mat", time="stim:1", pulsewidth="stim:3", current="stim:2"
    )
    # By hand: the later of the two 100 s samples holds, nothing while the current is off.
    assert time.tolist() == [100.0, 101.0, 103.0, 105.0, 106.0, 110.0]
    assert pulsewidth.tolist() == [0.0, 200.0, 0.0, 150.0, 0.0, 0.0]
    cli(
        "import", tmp_path / "log.mat", "--programme-time", "stim:1",
        "--programme-pulsewidth", "stim:3", "--programme-current", "stim:2",
        "--out", tmp_path / "log.csv",
    )
    rows = [
        line.split(",")
        for line in (tmp_path / "log.csv").read_text().splitlines()[2:]
    ]
    assert [float(t) for t, _ in rows] == time.tolist()
    assert [float(p) for _, p in rows] == pulsewidth.tolist()
    _, without_current = fesknee.read_programme(
        tmp_path / "log.mat", time="stim:1", pulsewidth="stim:3"
    )
    assert without_current.tolist() == [0.0, 200.0, 250.0, 150.0, 0.0, 0.0]
    back = [row[:] for row in STIM_LOG]
    back[3][0] = 100.5
    mat_file(tmp_path / "back.mat", "stim", back)
    with pytest.raises(ValueError, match=r"time `stim:1`: sample 4 \(time 100.5 s\) is before"):
        fesknee.read_programme(tmp_path / "back.mat", time="stim:1", pulsewidth="stim:3")
    with pytest.raises(ValueError, match="no numeric variable `amps`"):
        fesknee.read_programme(tmp_path / "log.mat", time="stim:1", pulsewidth="amps")
    with pytest.raises(OSError, match="missing.mat"):
        fesknee.read_programme(tmp_path / "missing.mat", time="1", pulsewidth="2")


def test_fit_passive_is_the_cli_fit(trials, tmp_path):
    data = trials / "pendulum.csv"
    cli("fit", "passive", "--data", data, "--out", tmp_path / "cli.json", *TINY_FLAGS)
    want = json.loads((tmp_path / "cli.json").read_text())
    model = fesknee.fit_passive(fesknee.read_trial(data), progress=False, **TINY)
    got = model.to_dict()
    assert got["stage1"]["mse"] == want["stage1"]["mse"]
    assert got == want
    # Saved, it is the CLI's file, read back the same.
    model.save(tmp_path / "py.json")
    assert fesknee.Model.load(tmp_path / "py.json").to_dict() == want


def test_bad_settings_are_named_by_their_keyword(trials, tmp_path):
    trial = fesknee.read_trial(trials / "pendulum.csv")
    with pytest.raises(ValueError, match="population must be 4 to 10000"):
        fesknee.fit_passive(trial, population=1, progress=False)
    with pytest.raises(ValueError, match="dt must be in"):
        fesknee.fit_passive(trial, dt=1.0, progress=False)
    with pytest.raises(ValueError, match="optimizer: unknown variant `newton`"):
        fesknee.fit_passive(trial, optimizer="newton", progress=False)
    session = session_file(tmp_path / "session.toml", trials, "fit")
    with pytest.raises(ValueError, match="restarts must be 1 to 20, got 0"):
        fesknee.fit_session(session, restarts=0, progress=False)
    with pytest.raises(ValueError, match="passive: unknown variant `kept`"):
        fesknee.fit_session(session, passive="kept", progress=False)


def test_validate_is_the_cli_validate(trials, tmp_path):
    data = trials / "pendulum.csv"
    cli("fit", "passive", "--data", data, "--out", tmp_path / "m.json", *TINY_FLAGS)
    want = json.loads(cli("validate", "--model", tmp_path / "m.json", "--data", data, "--json"))
    got = fesknee.Model.load(tmp_path / "m.json").validate(fesknee.read_trial(data))
    assert got == want


def test_a_passive_model_swings_from_its_release(trials, tmp_path):
    data = trials / "pendulum.csv"
    cli("fit", "passive", "--data", data, "--out", tmp_path / "m.json", *TINY_FLAGS)
    model = fesknee.Model.load(tmp_path / "m.json")
    swing = model.simulate(release_deg=40.0, duration=2.0, rate=50.0)
    assert len(swing["time"]) == 101 and swing["time"][-1] == pytest.approx(2.0)
    # rapier holds the pose in f32: 40° to 1e-5°.
    assert swing["angle"][0] == pytest.approx(40.0, abs=1e-5)
    assert np.all(swing["pulsewidth"] == 0.0)
    with pytest.raises(ValueError, match="the output rate must be in"):
        model.simulate(release_deg=40.0, rate=0.0)
    with pytest.raises(ValueError, match="release angle must be within ±180°"):
        model.simulate(release_deg=400.0)
    with pytest.raises(ValueError, match="no complete model"):
        model.simulate()
    with pytest.raises(ValueError, match=r"programme pulsewidth\[1\]: 900 is outside 0–500 µs"):
        model.simulate(([0.0, 1.0], [0.0, 900.0]))
    # Logged on the Unix clock with no trial beside it: 56 years of pulses from 0 s, refused
    # (it once asked for them, and the allocation aborted the interpreter).
    with pytest.raises(ValueError, match="programme time: .* is more than 3600 s after 0 s"):
        model.simulate(([1.77e9, 1.77e9 + 1.0], [0.0, 300.0]))
    with pytest.raises(ValueError, match="programme: a programme CSV's path or a"):
        model.simulate(5)
    with pytest.raises(OSError, match="nofile.csv: cannot read"):
        model.simulate("nofile.csv")


@pytest.fixture(scope="module")
def complete(trials, tmp_path_factory):
    """Stage 1 and a one-iteration stage 2 by the CLI, the same by Python."""
    d = tmp_path_factory.mktemp("complete")
    pendulum, fes = trials / "pendulum.csv", trials / "fes.csv"
    cli("fit", "passive", "--data", pendulum, "--out", d / "stage1.json", *TINY_FLAGS)
    stage2 = ["--generations", "1", "--render-iterations", "1"]
    cli("fit", "active", "--data", fes, "--model", d / "stage1.json",
        "--stimulation", trials / "fes-programme.csv", "--out", d / "cli.json", *stage2)
    model = fesknee.fit_active(
        fesknee.read_trial(fes),
        fesknee.Model.load(d / "stage1.json"),
        stimulation=trials / "fes-programme.csv",
        generations=1,
        render_iterations=1,
        progress=False,
    )
    return json.loads((d / "cli.json").read_text()), model


def test_fit_active_is_the_cli_fit(complete):
    want, model = complete
    got = model.to_dict()
    assert got["stage2"]["mse"] == want["stage2"]["mse"]
    assert got == want


def test_score_session_is_the_cli_validate_session(complete, trials, tmp_path):
    # The complete model scored on a session of its own FES trial after a pendulum test.
    want_model, model = complete
    (tmp_path / "m.json").write_text(json.dumps(want_model))
    session = session_file(tmp_path / "session.toml", trials, "validate")
    want = json.loads(cli("validate", "--model", tmp_path / "m.json", "--session", session, "--json"))
    got = fesknee.Model.load(tmp_path / "m.json").score_session(session)
    assert got == want
    assert [s["name"] for s in got] == ["pendulum", "fes"]
    # A model without fatigue: its muscle is fresh at every start.
    assert [s["fitness_start"] for s in got] == [1.0, 1.0]
    with pytest.raises(OSError, match="nosession.toml"):
        model.score_session(tmp_path / "nosession.toml")
    # Calibrated on each validation FES trial's first 5 s (of 10), as the CLI's.
    want = json.loads(cli("validate", "--model", tmp_path / "m.json", "--session", session,
                          "--calibrate", "5", "--json"))
    got = fesknee.Model.load(tmp_path / "m.json").score_session(session, calibrate=5.0)
    assert got == want
    assert [t["name"] for t in got] == ["fes"]
    # A model without fatigue expects a fresh muscle.
    assert got[0]["expected"]["fitness"] == 1.0
    # A model whose session fit did not pin its fatigue says so, as the CLI's `warning:`.
    unpinned = dict(want_model, session={
        "file": "s.toml", "trials": [], "correlated": [],
        "estimates": [{"name": "fatigue T_fat (s)", "value": 400.0, "std_error": 3000.0}],
    })
    (tmp_path / "u.json").write_text(json.dumps(unpinned))
    with pytest.warns(UserWarning, match=r"does not pin the muscle's fatigue \(fatigue T_fat \(s\)\)"):
        fesknee.Model.load(tmp_path / "u.json").score_session(session)


def test_step_at_rest_balances_gravity(complete):
    # At the model's rest angle the leg hangs still: the knee moment unstimulated is the one
    # that holds it against gravity, g ((m1 r1 + m2 q2) sin θ + m2 r2 cos θ) (SPEC §2.1).
    _, model = complete
    m = model.to_dict()
    rest = m["stage2"]["rest_deg"]
    body = m["body"]
    lever = body["m1"] * body["r1"] + body["m2"] * body["q2"]
    theta = math.radians(rest)
    gravity = 9.81 * (lever * math.sin(theta) + body["m2"] * body["r2"] * math.cos(theta))
    assert model.step(rest, 0.0, 0.0, 0.001) == pytest.approx(gravity, abs=0.02 * abs(gravity) + 0.02)
    with pytest.raises(ValueError, match="pulsewidth must be within 0–500 µs"):
        model.step(rest, 0.0, 900.0, 0.001)
    with pytest.raises(ValueError, match="velocity must be finite"):
        model.step(rest, math.nan, 0.0, 0.001)


def test_the_stimulated_model_follows_its_programme(complete):
    _, model = complete
    t = np.arange(0, 10, 0.04)
    pw = np.where((t >= 1.0) & (t < 4.0), 300.0, 0.0)
    run = model.simulate((t, pw), duration=8.0, rate=25.0)
    assert run["pulsewidth"][50] == 300.0 and run["pulsewidth"][150] == 0.0
    # The quadriceps extends the knee: the stimulated leg rises above where it hung.
    assert run["angle"][int(3.5 * 25)] > run["angle"][0] + 5.0


def test_an_interrupted_fit_leaves_a_checkpoint_it_resumes_from(trials, tmp_path):
    trial = fesknee.read_trial(trials / "pendulum.csv")
    budget = dict(dynamics="rigid", optimizer="ga", population=20, generations=200, dt=0.002)
    whole = fesknee.fit_passive(trial, progress=False, **budget)
    checkpoint = tmp_path / "fit.checkpoint.json"
    fitting = threading.Event()
    fitting.set()

    # Ctrl-C once the first checkpoint is saved, repeated until the fit has stopped (a signal
    # that lands between two generations' checks is then not the test's only chance); only
    # the first one raises.
    def interrupt_once_saved():
        while not checkpoint.exists():
            time.sleep(0.01)
        while fitting.is_set():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)

    interrupted = []

    def once(signum, frame):
        if not interrupted:
            interrupted.append(signum)
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, once)
    try:
        threading.Thread(target=interrupt_once_saved, daemon=True).start()
        with pytest.raises(KeyboardInterrupt):
            fesknee.fit_passive(trial, checkpoint=checkpoint, progress=False, **budget)
    finally:
        fitting.clear()
        time.sleep(0.1)
        signal.signal(signal.SIGINT, previous)
    saved = json.loads(checkpoint.read_text())
    assert 0 < saved["generation"] < budget["generations"]
    resumed = fesknee.fit_passive(trial, checkpoint=checkpoint, progress=False, **budget)
    assert resumed.stage1_mse == whole.stage1_mse
    assert resumed.to_dict()["passive"] == whole.to_dict()["passive"]
