"""Real signals on real processes: a sweep stops cleanly, leaves no process behind, resumes exactly once."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sweep import FAKE, REGISTER, read_lines, register_commands, stable

from gainsynth import pipeline as cert_mod
from gainsynth.sweep import RESULTS_FILE

N_POINTS = 30
GRID = 'k1 = "1:30:6"\nk3 = "0.1:5:log5"\nmethods = ["fake"]\n[options.fake]\nfake_sleep = 0.1\n'


@pytest.fixture
def cli(run_cli, monkeypatch):
    register_commands()
    monkeypatch.setitem(cert_mod.FAMILIES, "fake", FAKE)
    return run_cli


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, ppid) of a live process, None when it is gone (a zombie counts as gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    state, ppid = text.rsplit(")", 1)[1].split()[:2]
    return None if state in ("Z", "X") else (state, int(ppid))


def descendants(root: int) -> set[int]:
    """Every live process below ``root`` (workers, the multiprocessing resource tracker, ...)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None:
                children.setdefault(st[1], []).append(int(entry))
    out, todo = set(), [root]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def wait_gone(pids: set[int], timeout: float = 30.0) -> set[int]:
    """The pids still alive after waiting up to ``timeout`` for all of them to exit."""
    deadline = time.monotonic() + timeout
    alive = {p for p in pids if _stat(p) is not None}
    while alive and time.monotonic() < deadline:
        time.sleep(0.05)
        alive = {p for p in alive if _stat(p) is not None}
    return alive


def _ignore_sigint() -> None:
    # what a non-interactive shell does to a background job (`gainsynth sweep ... &`)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def start_sweep(tmp_path: Path) -> tuple[subprocess.Popen, Path, Path]:
    """A 2-worker sweep, not on a terminal, SIGINT inherited as ignored; returns once it is mid-way."""
    out, grid = tmp_path / "o", tmp_path / "grid.toml"
    grid.write_text(GRID)
    proc = subprocess.Popen([sys.executable, "-c", REGISTER, "sweep", "--grid", str(grid), "--out", str(out),
                             "--workers", "2", "--chunk-size", "1", "--no-report", "--no-progress"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, preexec_fn=_ignore_sigint)
    results = out / RESULTS_FILE
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.exists() and results.read_bytes().count(b"\n") >= 2:
            return proc, out, grid
        if proc.poll() is not None:
            pytest.fail(f"sweep ended before the signal: {proc.communicate()[1].decode()}")
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail("sweep produced no results in time")


def resume_and_check(cli, out: Path, grid: Path, tmp_path: Path) -> None:
    before = len(read_lines(out))
    assert before < N_POINTS, "the signal must land mid-way"
    code, stdout, stderr = cli("sweep", "--grid", grid, "--out", out, "--resume", "--executor", "inline",
                               "--no-progress", "--no-report")
    assert code == 0, stderr
    assert f"{N_POINTS - before} computed now, {before} resumed" in stdout
    lines = read_lines(out)
    assert sorted(r["index"] for r in lines) == list(range(N_POINTS))       # every point exactly once
    code, _, stderr = cli("sweep", "--grid", grid, "--out", tmp_path / "clean", "--executor", "inline",
                          "--no-progress", "--no-report")
    assert code == 0, stderr
    assert stable(lines) == stable(read_lines(tmp_path / "clean"))
    assert not (out / ".sweep.lock").exists()


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_workers_flushes_and_resumes_once(tmp_path, cli, signum, code):
    proc, out, grid = start_sweep(tmp_path)
    procs = descendants(proc.pid)
    assert len(procs) >= 2, "expected the worker processes below the sweep"
    try:
        os.kill(proc.pid, signum)                    # the parent only, as `kill -INT PID` does
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == code, stderr.decode()
    err = stderr.decode()
    assert f"interrupted by {signal.Signals(signum).name}" in err and "rerun with --resume" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert wait_gone(procs) == set(), "worker / resource-tracker processes survived the sweep"
    # everything finished before the stop is on disk, complete lines only
    data = (out / RESULTS_FILE).read_bytes()
    assert data.endswith(b"\n") and all(json.loads(line)["index"] >= 0 for line in data.splitlines())
    resume_and_check(cli, out, grid, tmp_path)


def test_sigkill_of_parent_alone_leaves_no_orphans(tmp_path, cli):
    """SIGKILL to the parent only: the workers notice and exit by themselves, the tracker follows."""
    proc, out, grid = start_sweep(tmp_path)
    procs = descendants(proc.pid)
    assert len(procs) >= 2
    try:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.stdout.close(), proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    try:
        assert wait_gone(procs) == set(), "orphaned worker processes kept running after the parent died"
    finally:
        for p in procs:                              # never leave them behind, even when the test fails
            if _stat(p) is not None:
                os.kill(p, signal.SIGKILL)
    resume_and_check(cli, out, grid, tmp_path)
