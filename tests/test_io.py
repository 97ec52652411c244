"""One atomic-write helper: the target is old or complete new content, never a leftover temp file."""
import os

import pytest

from gainsynth._io import atomic_write, check_writable
from gainsynth.errors import BadInputError


def test_writes_and_replaces(tmp_path):
    p = tmp_path / "a.json"
    atomic_write(p, "one\n")
    atomic_write(p, b"two\n")
    assert p.read_text() == "two\n" and os.listdir(tmp_path) == ["a.json"]


def test_directory_or_missing_folder_is_bad_input(tmp_path):
    with pytest.raises(BadInputError, match="is a directory"):
        atomic_write(tmp_path, "x")
    with pytest.raises(BadInputError, match="does not exist"):
        check_writable(tmp_path / "no" / "f.json")
    assert os.listdir(tmp_path) == []


def test_failure_mid_write_leaves_old_content_and_no_temp(tmp_path, monkeypatch):
    p = tmp_path / "a.json"
    p.write_text("old")

    def boom(*a):
        raise OSError("disk full")
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        atomic_write(p, "new")
    assert p.read_text() == "old" and os.listdir(tmp_path) == ["a.json"]


def test_written_file_has_normal_permissions(tmp_path):
    import gainsynth._io as io
    p = atomic_write(tmp_path / "f.txt", "x")
    assert p.stat().st_mode & 0o777 == 0o666 & ~io._UMASK


# ----------------------------------------------------------------------------- what a target may be
# Attack class 7 of the trust issue (#16): a write must never replace a device, FIFO or socket,
# nor write under /proc or /sys.  Special files are made in tmp_path only (never /dev).
import socket  # noqa: E402
import stat  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from gainsynth._io import FORBIDDEN_ROOTS, check_output_dir  # noqa: E402


def _fifo(tmp_path):
    p = tmp_path / "pipe"
    os.mkfifo(p)           # nothing ever opens it, so no test can block on it
    return p


def _char_device(tmp_path):
    p = tmp_path / "null-like"
    os.mknod(p, stat.S_IFCHR | 0o600, os.makedev(1, 3))
    return p


@pytest.fixture
def unix_socket(tmp_path):
    p = tmp_path / "sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(p))
    yield p
    s.close()


@pytest.mark.parametrize("make, kind, test", [
    (_fifo, "FIFO", stat.S_ISFIFO), (_char_device, "character device", stat.S_ISCHR)])
def test_fifo_and_device_are_refused_and_left_alone(tmp_path, make, kind, test):
    target = make(tmp_path)
    for attempt in (check_writable, lambda p: atomic_write(p, "x")):
        with pytest.raises(BadInputError, match=kind):
            attempt(target)
    assert test(os.lstat(target).st_mode)            # still the special file, not a regular one
    assert sorted(os.listdir(tmp_path)) == [target.name]     # no temporary file left


def test_socket_is_refused_and_left_alone(tmp_path, unix_socket):
    with pytest.raises(BadInputError, match="socket"):
        atomic_write(unix_socket, "x")
    assert stat.S_ISSOCK(os.lstat(unix_socket).st_mode)


def test_symlink_to_special_file_is_refused(tmp_path):
    link = tmp_path / "out.json"
    link.symlink_to(_fifo(tmp_path))
    with pytest.raises(BadInputError, match="FIFO"):
        atomic_write(link, "x")
    assert link.is_symlink() and stat.S_ISFIFO(os.stat(link).st_mode)


def test_symlink_is_written_through_and_kept(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real.name)                       # relative link
    assert check_writable(link) == real.resolve()
    atomic_write(link, "new")
    assert link.is_symlink() and os.readlink(link) == real.name
    assert real.read_text() == "new" and sorted(os.listdir(tmp_path)) == ["link.json", "real.json"]


def test_dangling_symlink_creates_its_target(tmp_path):
    (tmp_path / "d").mkdir()
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "d" / "new.json")
    atomic_write(link, "x")
    assert link.is_symlink() and (tmp_path / "d" / "new.json").read_text() == "x"


def test_dangling_symlink_into_missing_directory_is_refused(tmp_path):
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "nowhere" / "new.json")
    with pytest.raises(BadInputError, match="does not exist"):
        atomic_write(link, "x")
    assert os.listdir(tmp_path) == ["link.json"]


def test_symlink_loop_is_bad_input(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(BadInputError, match="cannot write"):
        atomic_write(a, "x")
    assert a.is_symlink() and b.is_symlink()


def test_symlink_to_directory_is_refused(tmp_path):
    (tmp_path / "d").mkdir()
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "d")
    with pytest.raises(BadInputError, match="is a directory"):
        atomic_write(link, "x")
    assert os.listdir(tmp_path / "d") == []


def test_proc_and_sys_are_refused_without_writing():
    assert Path("/proc") in FORBIDDEN_ROOTS and Path("/sys") in FORBIDDEN_ROOTS
    for p in (Path("/proc/self/does-not-exist-gainsynth"), Path("/sys/does-not-exist-gainsynth")):
        with pytest.raises(BadInputError, match="is under"):
            check_writable(p)
        assert not p.exists()


def test_forbidden_root_is_a_parameter_and_applies_through_symlinks(tmp_path):
    fake_root = tmp_path / "fakeproc"
    fake_root.mkdir()
    link = tmp_path / "out.json"
    link.symlink_to(fake_root / "status")
    with pytest.raises(BadInputError, match="is under"):
        check_writable(fake_root / "status", forbidden_roots=[fake_root])
    with pytest.raises(BadInputError, match="is under"):
        check_writable(link, forbidden_roots=[fake_root])
    with pytest.raises(BadInputError, match="is under"):
        check_output_dir(fake_root / "sub", forbidden_roots=[fake_root])
    assert check_writable(tmp_path / "ok.json", forbidden_roots=[fake_root]) == (tmp_path / "ok.json").resolve()
    assert os.listdir(fake_root) == []


def test_unwritable_directory_is_refused(tmp_path, monkeypatch):
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == tmp_path else real_access(p, mode))
    with pytest.raises(BadInputError, match="not writable"):
        check_writable(tmp_path / "f.json")      # we are root, so the permission bits alone cannot show it


def test_output_dir_checks_its_named_files(tmp_path):
    _fifo(tmp_path)
    assert check_output_dir(tmp_path, ["a.json"]) == tmp_path
    assert check_output_dir(tmp_path / "new", ["pipe"]) == tmp_path / "new"    # absent: created later
    with pytest.raises(BadInputError, match="FIFO"):
        check_output_dir(tmp_path, ["a.json", "pipe"])
    with pytest.raises(BadInputError, match="character device"):
        check_output_dir(_char_device(tmp_path))
    assert not (tmp_path / "new").exists()


# ----------------------------------------------------------------------------- the same through the CLI
CERTIFY = ("certify", "--k", 30, 1, 0.5, 0.001, "--no-sim", "--method", "prop1")


def test_certify_save_to_fifo_is_refused_before_solving(tmp_path, run_cli, monkeypatch):
    import gainsynth.pipeline as pipeline

    def no_solve(*a, **k):
        raise AssertionError("solved although the --save target is refused")
    monkeypatch.setattr(pipeline, "run_methods", no_solve)
    fifo = _fifo(tmp_path)
    code, out, err = run_cli(*CERTIFY, "--save", fifo)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and err.count("\n") == 1 and "FIFO" in err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and os.listdir(tmp_path) == ["pipe"]


@pytest.mark.parametrize("make", [_char_device, _fifo])
def test_certify_save_to_special_file_exits_2(tmp_path, run_cli, make):
    target = make(tmp_path)
    mode = os.lstat(target).st_mode
    t0 = time.perf_counter()
    code, _, err = run_cli(*CERTIFY, "--save", target)
    assert code == 2 and err.count("\n") == 1 and "regular files only" in err
    assert os.lstat(target).st_mode == mode
    del t0       # how fast it refuses is a benchmark matter; here: it refused, nothing replaced


def test_certify_save_through_symlink_keeps_the_link(tmp_path, run_cli):
    link = tmp_path / "cert.json"
    link.symlink_to("real.json")
    code, out, _ = run_cli(*CERTIFY, "--save", link)
    assert code == 1 and "certificate written" in out          # prop1 is infeasible: exit 1, file written
    assert link.is_symlink() and '"format": "gainsynth-certificate/1"' in (tmp_path / "real.json").read_text()
    code, _, _ = run_cli("verify", link)
    assert code == 1          # consistent file, required method not certified


def test_certify_save_under_proc_is_refused_before_solving(run_cli, monkeypatch):
    import gainsynth.pipeline as pipeline
    monkeypatch.setattr(pipeline, "run_methods", lambda *a, **k: pytest.fail("solved"))
    code, _, err = run_cli(*CERTIFY, "--save", "/proc/self/does-not-exist-gainsynth")
    assert code == 2 and "under /proc" in err and err.count("\n") == 1


def test_check_junit_to_fifo_is_refused_before_checking(tmp_path, run_cli, monkeypatch):
    import gainsynth.check as check_mod
    monkeypatch.setattr(check_mod, "run_checks", lambda *a, **k: pytest.fail("checked"))
    spec = tmp_path / "gains.toml"
    spec.write_text('[[gainset]]\nname = "paper"\nk = [30, 1, 0.5, 0.001]\nrequire = "prop1"\n'
                    'methods = ["prop1"]\n')
    fifo = _fifo(tmp_path)
    code, _, err = run_cli("check", spec, "--junit", fifo)
    assert code == 2 and "FIFO" in err and err.count("\n") == 1
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_sweep_out_with_fifo_results_is_refused_before_solving(tmp_path, run_cli, monkeypatch):
    import gainsynth.sweep as sweep_mod
    monkeypatch.setattr(sweep_mod, "run_sweep", lambda *a, **k: pytest.fail("swept"))
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "results.jsonl")
    code, _, err = run_cli("sweep", "--k1", "30", "--k2", "1", "--k3", "0.5", "--k4", "0.001",
                           "-m", "prop1", "--out", out, "--executor", "inline")
    assert code == 2 and "FIFO" in err and err.count("\n") == 1
    assert stat.S_ISFIFO(os.lstat(out / "results.jsonl").st_mode)


def test_sweep_out_with_device_report_file_is_refused(tmp_path, run_cli):
    out = tmp_path / "out"
    out.mkdir()
    os.mknod(out / "report.html", stat.S_IFCHR | 0o600, os.makedev(1, 3))
    code, _, err = run_cli("sweep", "--k1", "30", "-m", "prop1", "--out", out, "--executor", "inline")
    assert code == 2 and "character device" in err
    assert stat.S_ISCHR(os.lstat(out / "report.html").st_mode) and sorted(os.listdir(out)) == ["report.html"]


def test_report_refuses_a_fifo_among_its_files(tmp_path, run_cli):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "results.jsonl")            # reading it would block: refused first
    (out / "sweep.json").write_text("{}")
    code, _, err = run_cli("report", out)
    assert code == 2 and "FIFO" in err and err.count("\n") == 1


def test_simulate_out_with_fifo_is_refused_before_flying(tmp_path, run_cli, monkeypatch):
    import gainsynth.circuit.circuit as circuit_mod
    monkeypatch.setattr(circuit_mod, "run_circuit", lambda *a, **k: pytest.fail("flown"))
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "segments.json")
    code, _, err = run_cli("simulate", "--out", out, "--no-plots")
    assert code == 2 and "FIFO" in err and err.count("\n") == 1
    code, _, err = run_cli("simulate", "--out", "/proc/self/gainsynth-out", "--no-plots")
    assert code == 2 and "under /proc" in err
