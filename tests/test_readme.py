"""The README's commands and code run as written, so that it cannot drift from the program.

* Every ``tendonvib`` command line in the README (synopses included, their ``[optional]``
  parts dropped) parses with the command's own parser.
* The ``sh`` blocks and the ``python`` blocks run, in the README's order, in one fresh folder,
  with the installed console script and ``TENDONVIB_QUICK=1`` (every simulated signal
  shortened); the two lab files the identification examples read are made here with scipy.
  Each command must exit 0.
"""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from scipy import signal

from tendonvib.cli import build_parser

README = Path(__file__).resolve().parents[1] / "README.md"
EXE = Path(sys.executable).with_name("tendonvib")


def blocks() -> list[tuple[str, str]]:
    """(language, text) of every fenced block, in order."""
    return re.findall(r"^```(\w*)\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def command_lines(text: str) -> list[str]:
    """Shell lines of a block, continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", text)
    return [line.split("  #")[0].strip() for line in joined.splitlines() if line.strip() and not line.startswith("#")]


def test_every_command_line_parses():
    lines = [
        line
        for _, text in blocks()
        for line in command_lines(text)
        for line in [re.sub(r"^(\.venv/bin/)?tendonvib\b", "tendonvib", line)]
        if line.startswith("tendonvib ")
    ]
    assert len(lines) > 20
    parser = build_parser()
    for line in lines:
        words = shlex.split(re.sub(r"\[[^\]]*\]", "", line))[1:]
        try:
            parser.parse_args(words)
        except SystemExit as exc:
            pytest.fail(f"README line does not parse ({exc.code}): {line}")


def lab_files(folder: Path) -> None:
    """A lab's recordings: a 1 kHz multisine held by a DAC into the Table II plant, 40 s, a
    little sensor noise; the responses are sampled exactly (scipy's zero-order-hold
    discretisation), each sample taken before the DAC's update at that instant (the
    acceleration has a direct feedthrough); lab.csv with the acceleration in g, lab.mat with the
    displacement in mm. The discretised plant is run as its transfer function (``lfilter`` from
    rest, the same recursion as ``dlsim`` of the state space to 1e-13, without dlsim's loop in
    Python over the samples)."""
    fs, n = 1000.0, 40000
    t = np.arange(n) / fs
    k = np.arange(2, 101)
    phases = -np.pi * np.arange(k.size) * (np.arange(k.size) - 1) / k.size
    u = np.sum(np.cos(2 * np.pi * np.outer(k, t) / 2.0 + phases[:, None]), axis=0)
    u /= np.max(np.abs(u))
    wn, zeta, K = 80.09, 0.2499, -0.6789  # mm/V
    den = [1, 2 * zeta * wn, wn**2]
    outputs = {}
    for name, num in (("x_mm", [K * wn**2]), ("a_mmps2", [K * wn**2, 0, 0])):
        A, B, C, D, _ = signal.cont2discrete(signal.tf2ss(num, den), 1 / fs, method="zoh")
        b, a = signal.ss2tf(A, B, C, D)
        y = signal.lfilter(b[0], a, u)
        outputs[name] = y - D[0, 0] * (u - np.concatenate([[0.0], u[:-1]]))  # sampled before the update
    rng = np.random.default_rng(0)
    acc_g = outputs["a_mmps2"] * 1e-3 / 9.80665
    acc_g += 1e-3 * np.std(acc_g) * rng.standard_normal(n)
    np.savetxt(folder / "lab.csv", np.column_stack([t, u, acc_g]), delimiter=",", header="time_s,command [V],acc [g]",
               comments="")  # fmt: skip
    scipy.io.savemat(folder / "lab.mat", {"t": t, "u": u, "x": outputs["x_mm"]})


@pytest.mark.slow(cpu_s=260)  # about 30 commands, the sweeps and the control studies the longest
def test_the_readme_runs(tmp_path):
    lab_files(tmp_path)
    env = os.environ | {"TENDONVIB_QUICK": "1", "MPLBACKEND": "Agg"}
    ran = 0
    for language, text in blocks():
        if language == "sh":
            for line in command_lines(text):
                words = shlex.split(line)
                if words[0] == "tendonvib":
                    words[0] = str(EXE)
                elif words[:2] == ["python", "-m"]:
                    words[0] = sys.executable
                proc = subprocess.run(words, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
                assert proc.returncode == 0, f"{line}\n{proc.stderr}"
                ran += 1
        elif language == "python":
            proc = subprocess.run(
                [sys.executable, "-c", text], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
            )
            assert proc.returncode == 0, f"{text}\n{proc.stderr}"
            ran += 1
    assert ran > 15


def test_the_amplitude_control_table_is_the_committed_study():
    """The README's table of the amplitude-control study holds the numbers of the committed
    report's ``docs/reproduction/control.json``, to the digits it prints (half a unit of its last
    digit), so that the text cannot drift from the numbers."""
    import json

    study = json.loads((README.parent / "docs" / "reproduction" / "control.json").read_text())
    rows = re.findall(r"^\| (unloaded|soft|nominal|stiff|step) \| (\w+) \| (.+) \|$", README.read_text(), flags=re.M)
    assert len(rows) == 15
    keys = ("max_dev_pct", "rms_dev_pct", "max_command_V", "settling_s", "sensed_vs_true_pct")
    for load, controller, cells in rows:
        for key, cell in zip(keys, (c.strip() for c in cells.split("|")), strict=True):
            value = study[load][controller][key]
            if cell == "never":
                assert value is None, (load, controller, key)
                continue
            half_digit = 0.5 * 10.0 ** -(len(cell.split(".")[1]) if "." in cell else 0)
            assert abs(float(cell) - value) <= half_digit + 1e-12, (load, controller, key, cell, value)
