"""``correlate sweep SPEC`` through the CLI frame."""

from __future__ import annotations

import json

import pytest

import correlate.cli as cli

SPEC = """
[sweep]
name = "bag"
task = "correlate.sweep.tasks:VentedBagDrop"
method = "latin-hypercube"
samples = 60
seed = 4

[inputs."impact.velocity"]
distribution = "normal"
mean = 10.0
std = 1.0
unit = "m/s"

[inputs."bag.pressure"]
distribution = "uniform"
low = 1.5
high = 3.0
unit = "psi"

[[outputs]]
name = "peak_accel"
feature = "peak_acceleration"
channel = "accel_impactor_x"

[[outputs]]
name = "stroke"
feature = "stroke"
"""


@pytest.fixture(autouse=True)
def sweep_command(monkeypatch):
    if "sweep" not in cli.COMMAND_MODULES:  # until the lead lists it
        monkeypatch.setattr(cli, "COMMAND_MODULES", cli.COMMAND_MODULES + ["sweep"])


def main(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_sweep_runs_resumes_and_reports(tmp_path, capsys):
    spec = tmp_path / "bag.toml"
    spec.write_text(SPEC, encoding="utf-8")
    code, out, err = main(
        capsys,
        "sweep",
        str(spec),
        "--serial",
        "--json",
        "--max-samples",
        "20",
        "--exceed",
        "peak_accel=100g",
        "--exceed",
        "stroke=0.1 m",
    )
    assert code == 0, err
    r = json.loads(out)
    assert (r["ran"], r["stored"], r["missing"]) == (20, 20, 40)
    assert r["path"] == str(tmp_path / "bag.sweep")
    assert r["display"]["peak_accel"]["unit"] == "g"
    assert r["display"]["peak_accel"]["mean"] == pytest.approx(r["outputs"]["peak_accel"]["mean"] / 9.80665)
    e = r["exceedance"][0]
    assert e["limit"] == pytest.approx(100 * 9.80665) and e["n"] == 20
    code, out, err = main(
        capsys, "sweep", str(spec), "--serial", "--sensitivity", "stroke", "--plot", str(tmp_path / "fig.html")
    )
    assert code == 0, err
    assert "ran 40 now, 20 were stored" in out
    assert "rbd-fast sensitivity of stroke (60 samples)" in out
    html = (tmp_path / "fig.html").read_text(encoding="utf-8")
    assert html.count("plotly-graph-div") >= 3  # two envelopes, a sensitivity chart, the scatter matrix


def test_bad_spec_is_one_line_and_exit_2(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(SPEC.replace("std = 1.0", "std = -1.0"), encoding="utf-8")
    code, _out, err = main(capsys, "sweep", str(spec), "--serial")
    assert code == 2
    assert err.strip().splitlines() == [
        f'error: {spec}: key inputs."impact.velocity".std: Input should be greater than 0'
    ]
    assert not (tmp_path / "bad.sweep").exists()


def test_bad_limit_unit_and_unknown_output(tmp_path, capsys):
    spec = tmp_path / "bag.toml"
    spec.write_text(SPEC, encoding="utf-8")
    code, _, err = main(capsys, "sweep", str(spec), "--serial", "--max-samples", "2", "--exceed", "stroke=3 kPa")
    assert code == 2 and "cannot measure displacement" in err
    code, _, err = main(capsys, "sweep", str(spec), "--serial", "--no-run", "--exceed", "tendon=3 N")
    assert code == 2 and "no output 'tendon'" in err


def test_unreachable_scheduler_is_a_clear_error(tmp_path, capsys):
    spec = tmp_path / "bag.toml"
    spec.write_text(SPEC, encoding="utf-8")
    code, _, err = main(
        capsys, "sweep", str(spec), "--scheduler", "tcp://127.0.0.1:9", "--no-progress", "--connect-timeout", "1"
    )
    assert code == 2
    assert "cannot reach the Dask scheduler" in err and "--scheduler" in err
