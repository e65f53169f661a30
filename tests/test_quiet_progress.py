"""Progress and logging: plain lines (no carriage-return redraws) when stderr is not a terminal, one ``--quiet`` for
every command (``--no-progress`` kept for analyze), and a library that prints nothing unless asked."""

import re
from pathlib import Path

import pytest

from densesusp import cli, progress, sweep

from test_analysis_driver import _run  # a small trajectory with a thermo table


def test_analyze_writes_plain_progress_lines_to_a_log(tmp_path, capsys):
    run = _run(tmp_path)
    assert cli.main(["analyze", str(run), "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err  # capsys's stderr is not a terminal: no tqdm redraws
    assert re.search(r"^analyze: 3/3 frame \(100 %\), elapsed", err, re.M), err


@pytest.mark.parametrize("flag", ["--quiet", "--no-progress"])
def test_analyze_quiet_and_its_old_name(tmp_path, capsys, flag):
    run = _run(tmp_path)
    assert cli.main(["analyze", str(run), "--out", str(tmp_path / "a"), flag]) == 0
    assert "analyze:" not in capsys.readouterr().err


def test_every_command_takes_quiet():
    parser = cli.build_parser()
    for argv in (["run", "--out", "x"], ["prepare", "--out", "x"], ["sweep", "--out", "x"], ["analyze", "x"],
                 ["report", "x"], ["plot", "x"], ["view", "x"], ["lammps-deck", "--out", "x"],
                 ["import-lammps", "x"]):
        assert parser.parse_args(argv + ["--quiet"]).quiet is True, argv
        assert parser.parse_args(argv).quiet is False, argv
    assert set(parser._subparsers._group_actions[0].choices) == {  # noqa: SLF001 (argparse's own registry)
        "run", "prepare", "sweep", "analyze", "report", "plot", "view", "lammps-deck", "import-lammps"}


def _fake_sweep(monkeypatch):
    """run_sweep with the runs and their summaries replaced: only its progress and messages are exercised."""
    monkeypatch.setattr(sweep, "usable_state", lambda path: True)
    monkeypatch.setattr(sweep, "_run_point", lambda toml, point_dir, start: point_dir)
    monkeypatch.setattr(sweep, "summarize_point", lambda d, p=None, window=None: {
        "point": p.name, "group": p.group, "seed": p.seed, "friction": p.friction, "volume_fraction": 0.5,
        "steady": True})
    monkeypatch.setattr(sweep, "write_summary", lambda out, rows: None)
    monkeypatch.setattr(sweep, "write_ensemble", lambda out, rows: None)
    from conftest import base_config

    data = base_config(system__n_particles=500).to_dict()
    data["sweep"].update(rates=[1.0, 10.0], timesteps=[1e-4, 2e-5], friction=[False], parallel=1)
    from densesusp.config import RunConfig

    return RunConfig.from_dict(data)


def test_the_library_sweep_is_silent_unless_asked(tmp_path, monkeypatch, capsys):
    cfg = _fake_sweep(monkeypatch)
    rows = sweep.run_sweep(cfg, tmp_path / "s")
    assert len(rows) == 2
    assert capsys.readouterr().err == ""  # no bar, no lines, no messages (the logger is not configured)
    monkeypatch.setattr(progress, "STATUS_INTERVAL", 0.0)
    sweep.run_sweep(cfg, tmp_path / "s2", progress=True)
    err = capsys.readouterr().err
    assert "\r" not in err and re.search(r"^sweep: 2/2 point \(100 %\)", err, re.M), err


def test_docs_api_configures_only_the_densesusp_logger():
    text = (Path(__file__).parent.parent / "docs" / "api.md").read_text()
    script = text[text.index("```python"):]
    script = script[: script.index("```", 3)]
    assert "basicConfig" not in script and 'logging.getLogger("densesusp")' in script
