"""Faults: `rig render` and `rig estimate` killed (SIGKILL) at random points and rerun, and a full disk.

Each killed run is a real `rig` process.  The kill points come from a seeded generator: some while
the process starts up or renders its first view, the others a random few milliseconds after the
n-th image (or trial checkpoint) of the run appears, which lands them between views, between an
image and its manifest entry and inside renders.  After every kill the folder must hold no file
taken as complete that is not (every listed file matches its checksum); every rerun must leave
what was complete untouched, and the final folder must equal an uninterrupted run's byte for byte
(the estimates: except the timing fields, rig.evaluate.TIMING_FIELDS).
"""

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from rig.data import read_png, verify_dataset
from rig.evaluate import TIMING_FIELDS, without_timings

pytestmark = pytest.mark.render

RIG = [str(Path(sys.executable).parent / "rig")]
TRIALS = 6
RENDER = [
    "render",
    "--component",
    "table1-2pin",
    "--trials",
    str(TRIALS),
    "--angles",
    "0,45,135,225,315",
    "--spp",
    "4",
    "--seed",
    "5",
]
N_VIEWS = TRIALS * 5


def rig(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*RIG, *map(str, args)], capture_output=True, text=True, timeout=300, **kw)


def files_of(folder: Path) -> dict[str, bytes]:
    """Every file under a folder (dot files included), relative name -> bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def image_count(folder: Path) -> int:
    images = folder / "images"
    if not images.is_dir():
        return 0
    return sum(
        1 for d in images.iterdir() for f in d.iterdir() if f.name.endswith(".png") and not f.name.startswith(".")
    )


def kill_when(cmd, ready, delay_s: float, timeout_s: float = 120.0) -> int | None:
    """Start ``cmd``; once ``ready()`` is true wait ``delay_s`` and SIGKILL it.  Returns None when it
    was killed, else its exit code (it finished first)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + timeout_s
    while not ready():
        if proc.poll() is not None:
            return proc.returncode
        if time.monotonic() > end:
            proc.kill()
            raise AssertionError("the run neither got ready nor finished")
        time.sleep(0.001)
    time.sleep(delay_s)
    if proc.poll() is not None:
        return proc.returncode
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return None


def listed_files_are_complete(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file the manifest lists matches its checksum and decodes whole; returns name -> (inode,
    mtime_ns) of the listed files, to check that a rerun leaves them untouched."""
    manifest_path = folder / "manifest.json"
    if not manifest_path.exists():
        return {}
    manifest = json.loads(manifest_path.read_text())  # never half-written: it parses
    assert all(p.endswith("not rendered yet") for p in verify_dataset(folder)), verify_dataset(folder)
    w, h = manifest["image"]["window_px"][2:]
    stamps = {}
    for name in manifest["checksums"]:
        assert read_png(folder / name).shape == (h, w)
        st = (folder / name).stat()
        stamps[name] = (st.st_ino, st.st_mtime_ns)
    return stamps


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted render (a real `rig render` process)."""
    out = tmp_path_factory.mktemp("faults") / "reference"
    done = rig(*RENDER, "--out", out)
    assert done.returncode == 0, done.stderr
    assert f"rendered {N_VIEWS}, 0 already complete" in done.stdout
    return out


def kill_and_resume_render(out: Path, seed: int) -> int:
    """Start `rig render` into ``out`` and kill it at random points (while it starts up, during its
    first view, then twice a random few images on), checking the folder after each kill; returns
    the number of kills.  The caller finishes the run."""
    rng = np.random.default_rng(seed)
    cmd = [*RIG, *RENDER, "--out", str(out)]
    # each ready() reads ``started`` and ``done_before`` as set just before its own run starts
    wait = float(rng.uniform(0.2, 1.2))
    points = [
        (lambda: time.monotonic() - started > wait, 0.0),
        (lambda: (out / "truth.json").exists(), float(rng.uniform(0.0, 0.05))),
    ]
    for _ in range(2):
        step = int(rng.integers(2, 10))
        points.append((lambda step=step: image_count(out) >= done_before + step, float(rng.uniform(0.0, 0.03))))
    kills = 0
    for ready, delay in points:
        before = listed_files_are_complete(out)
        done_before = image_count(out)
        started = time.monotonic()
        rc = kill_when(cmd, ready, delay)
        assert rc in (None, 0)
        kills += rc is None
        after = listed_files_are_complete(out)  # nothing listed is partial
        assert {n: after[n] for n in before} == before  # nothing complete is redone (same inode and time)
    return kills


def test_render_killed_at_random_points_resumes_to_the_identical_dataset(tmp_path, reference, capsys):
    out = tmp_path / "killed"
    assert kill_and_resume_render(out, 20261213) >= 3
    before = listed_files_are_complete(out)
    assert main(RENDER + ["--out", str(out)]) == 0  # the last rerun, uninterrupted (in this process)
    assert f"rendered {N_VIEWS - len(before)}, {len(before)} already complete" in capsys.readouterr().out
    after = listed_files_are_complete(out)
    assert {n: after[n] for n in before} == before
    assert files_of(out) == files_of(reference)  # images, manifest (checksums) and truth; no temporaries


def test_resume_clears_stale_temporaries_and_renders_an_unlisted_view_again(tmp_path, reference, capsys):
    out = tmp_path / "set"
    shutil.copytree(reference, out)
    manifest = json.loads((out / "manifest.json").read_text())
    lost = "images/trial_0003/view_02.png"
    del manifest["checksums"][lost]  # killed after the image was in place, before the manifest said so
    manifest["complete"] = False
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    stale = [out / "images/trial_0003/.view_03.png.k3_x9a2b.tmp.png", out / ".manifest.json.0a1b2c3d.tmp.json"]
    for p in stale:
        p.write_bytes(b"half a file")
    before = listed_files_are_complete(out)
    assert main(RENDER + ["--out", str(out)]) == 0
    assert f"rendered 1, {N_VIEWS - 1} already complete" in capsys.readouterr().out
    assert not any(p.exists() for p in stale)
    after = listed_files_are_complete(out)
    assert {n: after[n] for n in before} == before
    assert files_of(out) == files_of(reference)


def test_a_run_killed_while_writing_its_first_manifest_starts_afresh(tmp_path, capsys):
    out = tmp_path / "set"
    out.mkdir()
    (out / ".manifest.json.0a1b2c3d.tmp.json").write_text('{"schema_version": 1, "sett')
    args = [a if a != str(TRIALS) else "1" for a in RENDER] + ["--out", str(out)]
    assert main(args) == 0
    assert "rendered 5, 0 already complete" in capsys.readouterr().out
    assert verify_dataset(out) == [] and not [p for p in out.rglob(".*") if p.is_file()]


# --------------------------------------------------------------------------- rig estimate


def canon(payload) -> str:
    """JSON text with sorted keys: compares NaN (withheld observations) as equal to NaN."""
    return json.dumps(payload, sort_keys=True)


def checkpoint_files(folder: Path, method: str) -> list[Path]:
    return [p for d in folder.glob(f".estimates-{method}-*.partial") for p in d.glob("trial_*.json")]


def kill_and_resume_estimate(out: Path, method: str, extra: list[str], seed: int) -> tuple[int, dict]:
    """Start `rig estimate` on ``out`` and kill it at random points (for a pose method first during
    its start-up; then twice right after a trial's checkpoint appears or a little later, inside
    the next trial), checking the checkpoints after each kill.  Returns the number of kills and
    every trial record checkpointed before the last kill; the caller finishes the run."""
    rng = np.random.default_rng(seed)
    cmd = [*RIG, "estimate", str(out), "--method", method, *extra]
    result = out / f"estimates-{method}.json"
    # each ready() reads ``started`` and ``saved`` as set just before its own run starts
    wait = float(rng.uniform(0.1, 0.5))
    points = [(lambda: time.monotonic() - started > wait, 0.0)] if method != "envelope" else []
    for _ in range(2):
        step = int(rng.integers(1, 3))
        points.append(
            (
                lambda step=step: len(checkpoint_files(out, method)) >= len(saved) + step or result.exists(),
                float(rng.uniform(0.0, 0.004 if method != "envelope" else 0.1)),
            )
        )
    kills, checkpointed = 0, {}
    for ready, delay in points:
        saved = {p.name: json.loads(p.read_text()) for p in checkpoint_files(out, method)}  # each one whole
        checkpointed.update(saved)
        started = time.monotonic()
        rc = kill_when(cmd, ready, delay)
        assert rc in (None, 0)
        kills += rc is None
        still = {p.name: canon(json.loads(p.read_text())) for p in checkpoint_files(out, method)}
        if still:  # (a run that finished has removed its checkpoint)
            assert all(still[n] == canon(r) for n, r in saved.items())
    checkpointed.update({p.name: json.loads(p.read_text()) for p in checkpoint_files(out, method)})
    return kills, checkpointed


@pytest.mark.parametrize("method, extra", [("joint", []), ("envelope", ["--envelope", "raster", "--angles", "fitted"])])
def test_estimate_killed_at_random_points_resumes_to_the_same_estimates(tmp_path, reference, method, extra):
    out = tmp_path / "set"  # the same folder for both runs: the payload names it
    shutil.copytree(reference, out)
    result = out / f"estimates-{method}.json"
    assert main(["estimate", str(out), "--method", method, *extra]) == 0  # uninterrupted
    expected = json.loads(result.read_text())
    result.unlink()
    kills, checkpointed = kill_and_resume_estimate(out, method, extra, 7 if method == "joint" else 8)
    assert kills >= 2
    assert main(["estimate", str(out), "--method", method, *extra]) == 0  # the last rerun, here
    got = json.loads(result.read_text())
    # nothing finished is redone: a trial checkpointed before a rerun keeps its record, down to the
    # times the first run measured (a recomputed trial would have measured its own)
    assert checkpointed and all(canon(got["trials"][r["trial"]]) == canon(r) for r in checkpointed.values())
    assert canon(without_timings(got)) == canon(without_timings(expected))
    # the timing fields are the only difference, and they are what TIMING_FIELDS names
    differ = {k for k in got if canon(got[k]) != canon(expected[k])} - {"trials"}
    differ |= {k for a, b in zip(got["trials"], expected["trials"]) for k in a if canon(a[k]) != canon(b[k])}
    assert differ and differ <= set(TIMING_FIELDS)
    assert not list(out.glob(".estimates-*"))  # the checkpoint is gone once the estimates are written
    assert not list(out.glob(".*.tmp*"))


def test_a_checkpoint_of_other_settings_is_never_reused(tmp_path, reference):
    from dataclasses import asdict

    from pipeline.features import FeatureOptions
    from rig.data import Checkpoint
    from rig.evaluate import estimate_dataset

    out = tmp_path / "set"
    shutil.copytree(reference, out)
    fresh = estimate_dataset(out, "joint", out=out / "estimates-joint.json")
    record = json.loads((out / "estimates-joint.json").read_text())["trials"][0]
    bogus = {k: v for k, v in record.items() if k != "trial"} | {"tips_mm": [[99.0, 99.0, 99.0]] * 2}

    def checkpoint(**options):
        return Checkpoint(
            out,
            "estimates-joint",
            {
                "method": "joint",
                "options": asdict(FeatureOptions(**options)),
                "outer_iterations": 10,
                "pin_sections": "round",
            },
        )

    other = checkpoint(band_rows=10)
    other.save(0, bogus)
    again = estimate_dataset(out, "joint")
    assert np.array_equal(again["trials"][0]["tips_mm"], fresh["trials"][0]["tips_mm"])
    assert other.path.is_dir()  # another run's checkpoint is left to that run
    # the same settings do read it back (so the check above could fail)
    checkpoint().save(0, bogus)
    assert np.asarray(estimate_dataset(out, "joint")["trials"][0]["tips_mm"]).max() == 99.0
    # another manifest (another dataset, or the same re-rendered) gives another key
    same = checkpoint()
    manifest = json.loads((out / "manifest.json").read_text())
    (out / "manifest.json").write_text(json.dumps({**manifest, "software": {"note": "re-rendered"}}))
    assert checkpoint().path != same.path


# --------------------------------------------------------------------------- full disk


def one_line_disk_full(stderr: str) -> str:
    """The one error line (other lines may only be the rig's notes, such as the Mitsuba variant)."""
    errors = [line for line in stderr.strip().splitlines() if line.startswith("rig: error:")]
    assert len(errors) == 1 and "Traceback" not in stderr and stderr.strip().endswith(errors[0]), stderr
    assert errors[0].startswith("rig: error: no space left on device while writing ")
    assert errors[0].endswith("; free space and rerun to resume")
    return errors[0]


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB tmpfs (root only); grown later with remount to 'free space'."""
    if os.geteuid() != 0 or not shutil.which("mount"):
        pytest.skip("needs root to mount a tmpfs")
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=True)


def test_render_on_a_full_disk_stops_clearly_and_resumes(small_disk, reference, capsys):
    out = small_disk / "set"
    args = RENDER + ["--out", str(out)]
    assert main(args) == 2
    line = one_line_disk_full(capsys.readouterr().err)
    assert str(out) in line
    before = listed_files_are_complete(out)  # the dataset is valid, just unfinished
    assert 0 < len(before) < N_VIEWS
    assert not [p for p in out.rglob(".*") if p.is_file()]  # the temporary went with the error
    subprocess.run(["mount", "-o", "remount,size=16m", str(small_disk)], check=True)  # free space
    assert main(args) == 0
    assert f"rendered {N_VIEWS - len(before)}, {len(before)} already complete" in capsys.readouterr().out
    after = listed_files_are_complete(out)
    assert {n: after[n] for n in before} == before
    assert files_of(out) == files_of(reference)


def test_estimate_on_a_full_disk_stops_clearly_and_resumes(small_disk, reference, capsys):
    subprocess.run(["mount", "-o", "remount,size=16m", str(small_disk)], check=True)
    out = small_disk / "set"
    shutil.copytree(reference, out)
    result = out / "estimates-iterative.json"
    assert main(["estimate", str(out), "--method", "iterative"]) == 0
    expected = json.loads(result.read_text())
    result.unlink()
    # fill the disk but for a few pages: the run checkpoints some trials, then the disk is full
    filler = small_disk / "filler"
    stat = os.statvfs(small_disk)
    filler.write_bytes(b"\0" * (stat.f_bavail * stat.f_frsize - 4 * 4096))
    capsys.readouterr()
    assert main(["estimate", str(out), "--method", "iterative"]) == 2
    one_line_disk_full(capsys.readouterr().err)
    assert not result.exists() and verify_dataset(out) == []  # the images are untouched
    kept = {p.name: canon(json.loads(p.read_text())) for p in checkpoint_files(out, "iterative")}
    assert 0 < len(kept) < TRIALS
    filler.unlink()  # free space, and rerun
    assert main(["estimate", str(out), "--method", "iterative"]) == 0
    got = json.loads(result.read_text())
    assert canon(without_timings(got)) == canon(without_timings(expected))
    for name, rec in kept.items():  # the trials finished before the disk filled were not redone
        assert canon(got["trials"][int(name[6:10])]) == rec


def test_a_full_disk_injected_at_the_write_layer(tmp_path, reference, monkeypatch, capsys):
    """Where no tmpfs can be mounted: ENOSPC from the OS at the n-th atomic write of `rig render`."""
    calls = {"n": 0}
    real_fsync = os.fsync

    def fsync(fd):
        calls["n"] += 1
        if calls["n"] >= 7:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    out = tmp_path / "set"
    args = RENDER + ["--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    one_line_disk_full(err)
    before = listed_files_are_complete(out)
    assert 0 < len(before) < N_VIEWS and not [p for p in out.rglob(".*") if p.is_file()]
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert main(args) == 0
    assert f"rendered {N_VIEWS - len(before)}, {len(before)} already complete" in capsys.readouterr().out
    assert files_of(out) == files_of(reference)


def test_a_library_reporting_a_full_disk_in_its_own_exception_gives_the_same_error(tmp_path):
    # OpenEXR raises RuntimeError("... No space left on device.") rather than an OSError
    from rig.core import DiskFullError, atomic_path

    target = tmp_path / "view_00.exr"
    target.write_bytes(b"old")
    with pytest.raises(DiskFullError, match=f"no space left on device while writing {target}"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"part")
            raise RuntimeError(f'Failed to write pixel data to image file "{tmp}". No space left on device.')
    assert target.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["view_00.exr"]
    with pytest.raises(RuntimeError, match="unrelated"), atomic_path(target):
        raise RuntimeError("unrelated")


def test_a_second_writer_of_the_same_folder_is_refused(tmp_path, reference, capsys):
    from rig.core import folder_lock

    out = tmp_path / "set"
    shutil.copytree(reference, out)
    with folder_lock(out, "rig render"):
        assert main(RENDER + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == f"rig: error: {out} is being written by another process (rig render); wait for it to finish"
    assert files_of(out) == files_of(reference)
    assert main(RENDER + ["--out", str(out)]) == 0  # the lock went with its holder
