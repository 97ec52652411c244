"""``gainsynth simulate``: exit codes, divergence, --json, --require-table2, atomic outputs."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from gainsynth.circuit import CircuitDivergedError, CircuitError, load_circuit, run_circuit
from gainsynth.circuit.report import write_outputs
from gainsynth.cli.simulate import plural, simulate
from gainsynth.errors import BadInputError, GainsynthError

ROOT = Path(__file__).resolve().parents[1]


def cli_app():
    app = typer.Typer()
    app.command("simulate")(simulate)

    @app.callback()
    def _root():
        """Test application."""

    return app


def invoke(*args):
    return CliRunner().invoke(cli_app(), ["simulate", *map(str, args)])


def strict_json(text):
    def no_constants(name):
        raise AssertionError(f"non-finite JSON constant {name}")
    return json.loads(text, parse_constant=no_constants)


def no_temporary_files(directory):
    return [p.name for p in Path(directory).iterdir() if p.name.endswith(".tmp")] == []


def test_error_types_sit_in_gainsynths_hierarchy():
    assert issubclass(CircuitError, BadInputError) and issubclass(CircuitError, ValueError)
    assert issubclass(CircuitDivergedError, GainsynthError)
    assert not issubclass(CircuitDivergedError, BadInputError)  # a result, not bad input


def test_diverging_run_raises_with_time_and_segment():
    with pytest.raises(CircuitDivergedError) as info:
        run_circuit("paper", dt=1.0)
    exc = info.value
    message = str(exc)
    assert message.startswith("simulation diverged at t = ") and "\n" not in message
    assert "dt = 1 s" in message and exc.segment == 2 and 2.5 <= exc.time <= 4.4
    # the attached result is what diverged: the first bad sample is at exc.time
    p = exc.result.positions
    first_bad = exc.result.t[(abs(p) > 1e6).any(axis=1) | ~(abs(p) < float("inf")).all(axis=1)][0]
    assert first_bad == pytest.approx(exc.time)


def test_cli_diverging_run_exits_1_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    result = invoke("--out", out, "--dt", "1")
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: simulation diverged at t = ")
    assert "nothing was written" in lines[0] and "Traceback" not in result.output
    assert not out.exists()
    as_json = invoke("--out", out, "--dt", "1", "--json")
    assert as_json.exit_code == 1
    payload = strict_json(as_json.stdout)
    assert payload["status"] == "diverged" and payload["segment"] == 3 and payload["files"] == []
    assert not out.exists()


def test_console_entry_point_maps_exit_codes(tmp_path):
    """Through the real entry point (gainsynth.cli.main): 2 bad input, 1 diverged; never a traceback."""
    def run(*args):
        return subprocess.run([sys.executable, "-c", "from gainsynth.cli import main; main()",
                               "simulate", "--out", str(tmp_path / "o"), *args],
                              capture_output=True, text=True, cwd=ROOT, timeout=300)
    bad = run("--gains", "30,-1,0.5,0")
    assert bad.returncode == 2 and bad.stderr.strip() == "error: --gains: k2 must be >= 0, got -1.0"
    diverged = run("--dt", "1", "--no-plots")
    assert diverged.returncode == 1, diverged.stderr
    assert len(diverged.stderr.strip().splitlines()) == 1 and "Traceback" not in diverged.stderr
    assert not (tmp_path / "o").exists()


def test_cli_accepts_the_classical_sta_gains(tmp_path):
    result = invoke("--out", tmp_path / "o", "--no-plots", "--gains", "30,0,0.5,0", "--json")
    assert result.exit_code == 0, result.output
    assert strict_json(result.stdout)["options"]["gains"] == [30.0, 0.0, 0.5, 0.0]


def test_cli_json_is_one_strict_object(tmp_path):
    out = tmp_path / "o"
    result = invoke("--out", out, "--no-plots", "--circuit", "paper-table2", "--json")
    assert result.exit_code == 0, result.output
    assert len(result.stdout.strip().splitlines()) == 1
    payload = strict_json(result.stdout)
    assert payload["status"] == "ok" and payload["circuit"] == "paper-table2"
    table2 = payload["table2"]
    assert table2["compared"] == 9 and table2["within"] == 9 and table2["all_within"]
    assert table2["required"] is False
    assert payload["figures"] == 0
    assert sorted(payload["files"]) == sorted(p.name for p in out.iterdir())
    ends = [s["end"] for s in payload["segments"]]
    assert ends == [r["simulated_end"] for r in table2["rows"]]


def test_table2_comparison_is_informational_unless_required(tmp_path):
    informational = invoke("--out", tmp_path / "a", "--no-plots")
    assert informational.exit_code == 0
    assert "8/9 within 0.1 m" in informational.stdout and "(informational)" in informational.stdout
    required = invoke("--out", tmp_path / "b", "--no-plots", "--require-table2")
    assert required.exit_code == 1  # the eight of 'paper' ends 0.205 m off Table 2
    assert "8/9 within 0.1 m" in required.stdout and "required: FAILED" in required.stdout
    assert (tmp_path / "b" / "table2_comparison.md").is_file()  # the result is kept
    as_json = invoke("--out", tmp_path / "c", "--no-plots", "--require-table2", "--json")
    assert as_json.exit_code == 1 and strict_json(as_json.stdout)["status"] == "table2-mismatch"
    loose = invoke("--out", tmp_path / "d", "--no-plots", "--require-table2", "--tolerance", "0.25")
    assert loose.exit_code == 0 and "9/9 within 0.25 m" in loose.stdout


def test_require_table2_without_published_points_is_bad_input(tmp_path):
    text = (ROOT / "gainsynth/circuit/paper.toml").read_text(encoding="utf-8")
    stripped = "\n".join(line for line in text.splitlines() if not line.startswith("expected_"))
    path = tmp_path / "bare.toml"
    path.write_text(stripped, encoding="utf-8")
    assert all(s.expected_end is None for s in load_circuit(str(path)).segments)
    result = invoke("--out", tmp_path / "o", "--circuit", path, "--require-table2")
    assert result.exit_code == 2 and "--require-table2" in result.stderr
    assert not (tmp_path / "o").exists()
    plain = invoke("--out", tmp_path / "o", "--circuit", path, "--no-plots")
    assert plain.exit_code == 0 and "comparison skipped" in plain.stdout


def test_out_that_is_a_file_is_bad_input_before_running(tmp_path):
    target = tmp_path / "taken"
    target.write_text("keep me", encoding="utf-8")
    result = invoke("--out", target)
    assert result.exit_code == 2 and "not a directory" in result.stderr
    assert target.read_text(encoding="utf-8") == "keep me"


def test_summary_counts_are_pluralised(tmp_path):
    assert [plural(n, "figure") for n in (0, 1, 2)] == ["0 figures", "1 figure", "2 figures"]
    result = invoke("--out", tmp_path / "o", "--no-plots")
    assert "wrote 4 files (0 figures) to" in result.stdout


def test_outputs_are_written_atomically(tmp_path, monkeypatch):
    """A failed write leaves the previous file intact and no temporary file behind."""
    import gainsynth._io as io_module

    result = run_circuit("paper")
    write_outputs(result, tmp_path, plots=False)
    before = (tmp_path / "segments.json").read_bytes()
    comparison_before = (tmp_path / "table2_comparison.json").read_bytes()
    real_replace = os.replace

    def failing_replace(src, dst):
        if Path(dst).name == "table2_comparison.json":
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(io_module.os, "replace", failing_replace)
    other = run_circuit("paper", disturbance="none")
    with pytest.raises(OSError):
        write_outputs(other, tmp_path, plots=False)
    assert no_temporary_files(tmp_path)
    assert (tmp_path / "segments.json").read_bytes() != before  # written before the failure ...
    assert (tmp_path / "table2_comparison.json").read_bytes() == comparison_before  # ... this one intact


@pytest.mark.slow
def test_cli_writes_every_figure(tmp_path):
    from gainsynth.circuit.plots import FIGURES

    out = tmp_path / "o"
    result = invoke("--out", out, "--circuit", "paper-table2")
    assert result.exit_code == 0, result.output
    assert f"wrote 12 files ({len(FIGURES)} figures)" in result.stdout
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert no_temporary_files(out)
