"""What ``tendonvib run`` leaves on disk when something goes wrong, through the installed console
script: a device or a FIFO in place of an output is never replaced, a resume that fails leaves
the partial file byte-identical, a damaged checkpoint is refused naming what does not fit and
the partial file is kept, and a checkpoint interval the loop cannot honour is refused."""

import os
import resource
import signal
import stat

import h5py
import numpy as np
import pytest
from fault_injection import Shim, build_shim, chunk_write_groups
from test_cli import SMALL, channels, refused, tendonvib

#: 5 s, a checkpoint every second (the shortest interval allowed): a run stopped after its second
#: checkpoint resumes from 2 s through two more checkpoints, the second of which (rows 60,000 to
#: 80,000) starts the channels' second HDF5 chunk (65,536 samples, 3.3 s at 20 kHz), where a resume
#: without room fails while it runs. A longer run only repeats these writes.
RUN = ["multisine-encoder", "--duration", "5", "--checkpoint", "1", "--quiet"]


def _file_size_limit(limit_bytes: int):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG, as on a full disk

    return limit


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A run stopped by Ctrl-C after its second checkpoint (kept as a resumable partial file),
    and the same run uninterrupted; returns (folder, partial bytes).

    Both run under the fault-injection shim (``tests/fault_injection.py``), which only counts
    their file calls here: the uninterrupted run's log gives the call at which the other sends
    itself SIGINT, the first chunk write of its second checkpoint, so that the run stops at the
    same point however busy the machine is (Ctrl-C is taken once that checkpoint is written).
    """
    folder = tmp_path_factory.mktemp("interrupted")
    records = tmp_path_factory.mktemp("interrupted-shim")  # outside the counted folder
    shim = Shim(build_shim(records), records / "runs")
    whole = shim.run(["run", *RUN, "--out", "whole.h5"], folder, folder, log=True)
    assert whole.returncode == 0, whole.stderr
    groups = chunk_write_groups(whole.calls)  # at the checkpoints at 1, 2, 3, 4 s, and the end
    assert len(groups) >= 5, groups
    first = shim.run(["run", *RUN, "--out", "r.h5"], folder, folder, signal_at=(groups[1], signal.SIGINT))
    err = first.stderr
    assert first.returncode == 130 and "keeps the run up to t = 2 s" in err, err
    partial = folder / "r.h5.partial"
    assert partial.exists() and not (folder / "r.h5").exists()
    return folder, partial.read_bytes()


def _fresh(interrupted, tmp_path):
    folder, data = interrupted
    (tmp_path / "whole.h5").write_bytes((folder / "whole.h5").read_bytes())
    (tmp_path / "r.h5.partial").write_bytes(data)
    return tmp_path / "r.h5.partial"


def test_a_run_stopped_after_its_checkpoints_resumes_bit_identically(interrupted, tmp_path):
    partial = _fresh(interrupted, tmp_path)
    resumed = tendonvib("run", *RUN, "--out", "r.h5", "--resume", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    a, b = channels(tmp_path / "whole.h5"), channels(tmp_path / "r.h5")
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert not partial.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5", "whole.h5"]


@pytest.mark.parametrize("room", [-1, 1 << 16])
def test_a_resume_that_fails_leaves_the_partial_file_byte_identical(interrupted, tmp_path, room):
    """With no room for the copy a resume works on, or room that runs out while it runs: the
    partial file is as it was, nothing else is left, and it still resumes."""
    partial = _fresh(interrupted, tmp_path)
    before = partial.read_bytes()
    proc = tendonvib(
        "run", *RUN, "--out", "r.h5", "--resume", cwd=tmp_path,
        preexec_fn=_file_size_limit(len(before) + room),
    )  # fmt: skip
    refused(proc, "r.h5.partial")
    assert partial.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5.partial", "whole.h5"]
    resumed = tendonvib("run", *RUN, "--out", "r.h5", "--resume", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr


def _tamper_rows(f, value):
    f["checkpoint"].attrs["rows"] = value


def _drop_fmu_state(f):
    engine = f["checkpoint/engine"]
    del engine[next(name for name in engine if name.startswith(("fmu_state", "x")))]


def _reshape_engine(f):
    engine = f["checkpoint/engine"]
    name = next(n for n in engine if engine[n].dtype == np.float64)
    data = engine[name][()]
    del engine[name]
    engine[name] = np.append(np.atleast_1d(data), 1.0)


def _bad_rngs(f):
    f["checkpoint"].attrs["rngs"] = "{not json"


def _bad_filter_state(f):
    blocks = f["checkpoint/blocks"]
    block = blocks[next(iter(blocks))]
    name = next(iter(block))
    data = block[name][()]
    del block[name]
    block[name] = np.zeros((data.shape[0] + 1, *data.shape[1:]))


def _nan_command(f):
    f["checkpoint/last_command"][...] = np.nan


DAMAGE = {
    "a negative row counter": (lambda f: _tamper_rows(f, -5), "row counter is -5"),
    "a huge row counter": (lambda f: _tamper_rows(f, 10**12), "row counter is 1000000000000"),
    "a row counter that is text": (lambda f: _tamper_rows(f, "many"), "not an integer"),
    "a missing FMU state": (_drop_fmu_state, "lacks"),
    "an engine state of the wrong shape": (_reshape_engine, "has shape"),
    "random-generator states that are not JSON": (_bad_rngs, "does not fit this run"),
    "a filter state that is not what was written": (_bad_filter_state, "has shape"),
    "a command that is not finite": (_nan_command, "not finite"),
}


@pytest.mark.parametrize("case", DAMAGE, ids=list(DAMAGE))
def test_a_damaged_checkpoint_is_refused_and_the_partial_file_kept(interrupted, tmp_path, case):
    damage, fragment = DAMAGE[case]
    partial = _fresh(interrupted, tmp_path)
    with h5py.File(partial, "r+") as f:
        if case == "a filter state that is not what was written" and "blocks" not in f["checkpoint"]:
            pytest.fail("the checkpoint of this run has no block state to damage")
        damage(f)
    before = partial.read_bytes()
    proc = tendonvib("run", *RUN, "--out", "r.h5", "--resume", cwd=tmp_path)
    refused(proc, "r.h5.partial", fragment)
    assert partial.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5.partial", "whole.h5"]


@pytest.mark.parametrize("option", ["--out", "--json"])
def test_force_never_replaces_a_device_node(tmp_path, option):
    """``--force`` onto /dev/null or /dev/full: refused; the device is still a device."""
    (tmp_path / "small.toml").write_text(SMALL)
    if option == "--json":  # one recording for both devices: identify only reads it
        run = tendonvib("run", "small.toml", "--out", "r.h5", "--quiet", cwd=tmp_path)
        assert run.returncode == 0, run.stderr
        recording = (tmp_path / "r.h5").read_bytes()
    for device in ("/dev/null", "/dev/full"):
        if option == "--out":
            proc = tendonvib("run", "small.toml", "--out", device, "--force", "--quiet", cwd=tmp_path)
        else:
            proc = tendonvib(
                "identify", "r.h5", "--input", "command_V", "--output", "cone_mm", "--json", device, "--force",
                "--band", "20", "100", cwd=tmp_path,
            )  # fmt: skip
            assert (tmp_path / "r.h5").read_bytes() == recording
        refused(proc, device, "character device", "never replaces")
        assert stat.S_ISCHR(os.stat(device).st_mode)
    if option == "--json":
        (tmp_path / "r.h5").unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.toml"]


def test_a_fifo_is_refused_and_a_link_is_replaced_not_its_target(tmp_path):
    (tmp_path / "small.toml").write_text(SMALL)
    os.mkfifo(tmp_path / "pipe.h5")
    refused(tendonvib("run", "small.toml", "--out", "pipe.h5", "--force", "--quiet", cwd=tmp_path), "FIFO")
    assert stat.S_ISFIFO(os.stat(tmp_path / "pipe.h5").st_mode)
    (tmp_path / "target.h5").write_bytes(b"keep me")
    os.symlink("target.h5", tmp_path / "link.h5")
    proc = tendonvib("run", "small.toml", "--out", "link.h5", "--force", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "target.h5").read_bytes() == b"keep me"
    assert not (tmp_path / "link.h5").is_symlink() and h5py.is_hdf5(tmp_path / "link.h5")


@pytest.mark.parametrize("value", ["1e-6", "0.5"])
def test_a_checkpoint_interval_below_one_chunk_is_refused(tmp_path, value):
    (tmp_path / "small.toml").write_text(SMALL)
    proc = tendonvib("run", "small.toml", "--out", "r.h5", "--checkpoint", value, cwd=tmp_path)
    refused(proc, f"checkpoint_s = {float(value):g} s", "at least 1 s", "--checkpoint")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.toml"]


def test_a_run_file_declaring_a_huge_channel_is_refused_before_reading(tmp_path):
    """A run file whose channel declares 10^12 samples (a damaged file): one line, no MemoryError."""
    (tmp_path / "small.toml").write_text(SMALL)
    assert tendonvib("run", "small.toml", "--out", "r.h5", "--quiet", cwd=tmp_path).returncode == 0
    with h5py.File(tmp_path / "r.h5", "r+") as f:
        del f["channels/cone_mm"]
        f["channels"].create_dataset("cone_mm", shape=(10**12,), dtype="f8", chunks=(65536,))
    proc = tendonvib("identify", "r.h5", "--input", "command_V", "--output", "cone_mm", cwd=tmp_path)
    refused(proc, "r.h5", "cone_mm", "1,000,000,000,000 samples")
