"""A sweep that survives a failed point: the other points run, summary.csv marks the failed one with its run.log's
last line and its frictional child as held, the CLI says so in one line (exit 2), `report` reads the sweep, and a
rerun after the cause is fixed runs only what did not finish."""

import json

import pandas as pd
import pytest

from densesusp import cli, sweep
from densesusp.cluster.local import Outcome, run_tasks
from test_study import tiny_sweep_config

BAD = "phi0.45_rate15_frictionless"


def _inject_other_run(point_dir):
    """A run directory that holds another configuration's run: resuming it is refused (a one-line error)."""
    point_dir.mkdir(parents=True)
    cfg = tiny_sweep_config().replace(shear__rate=99.0)
    cfg.write(point_dir / "config.toml")
    (point_dir / "checkpoint.npz").write_bytes(b"not a checkpoint")
    (point_dir / "run.json").write_text(json.dumps({"start_step": 0, "end_step": 10, "end_strain": None}))


@pytest.mark.parametrize("parallel", [1, 2])
def test_a_failed_point_holds_up_only_its_children(tmp_path, parallel, capsys):
    study = tmp_path / "study.toml"
    data = tiny_sweep_config().to_dict()
    data["sweep"].update(friction=[False, True], friction_strain=0.01, parallel=parallel)
    sweep.RunConfig.from_dict(data).write(study)
    out = tmp_path / "s"
    _inject_other_run(out / "points" / BAD)
    assert cli.main(["sweep", str(study), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("densesusp: error: sweep: 1 of 4 point(s) failed (1 held: their parent failed): "
                          f"{BAD}: error: run directory") and "another configuration" in err
    table = pd.read_csv(out / "summary.csv", keep_default_na=False)
    status = dict(zip(table["point"], table["status"]))
    assert status == {"phi0.45_rate10_frictionless": "done", "phi0.45_rate10_friction": "done", BAD: "failed",
                      "phi0.45_rate15_friction": "held"}
    error = dict(zip(table["point"], table["error"]))
    last = (out / "points" / BAD / "run.log").read_text().strip().splitlines()[-1]
    assert error[BAD] == last and last.startswith("error: run directory")  # the log's last line, verbatim
    assert "shear.rate = 99.0 there, 15.0 given" in error[BAD]
    assert error["phi0.45_rate15_friction"] == f"its parent {BAD} failed"
    assert not (out / "points" / "phi0.45_rate15_friction").exists()  # never started
    done = table[table["status"] == "done"]
    assert (done["strain_reached"].astype(float) > 0.007).all()
    assert list(pd.read_csv(out / "ensemble.csv")["point"]) == ["phi0.45_rate10_frictionless",
                                                                "phi0.45_rate10_friction"]
    if parallel == 1:  # --status of a local sweep; report: figures of the finished points, notes for the others
        capsys.readouterr()
        assert cli.main(["sweep", "--out", str(out), "--status", "--json"]) == 0
        st = json.loads(capsys.readouterr().out)
        assert {p["point"]: p["state"] for p in st["points"]} == status
        assert st["totals"]["done"] == 2 and st["totals"]["failed"] == 1 and st["totals"]["held"] == 1
        assert next(p for p in st["points"] if p["point"] == BAD)["error"] == error[BAD]
        assert cli.main(["report", str(out)]) == 0
        page = (out / "report.html").read_text()
        assert f"point {BAD} failed" in page and "point phi0.45_rate15_friction held" in page
        # the cause fixed, the same command runs the failed point and its child, nothing else
        stamp = (out / "points" / "phi0.45_rate10_friction" / "thermo.csv").stat().st_mtime_ns
        for name in ("config.toml", "checkpoint.npz", "run.json", "run.log"):
            (out / "points" / BAD / name).unlink()
        assert cli.main(["sweep", str(study), "--out", str(out), "--quiet"]) == 0
        assert set(pd.read_csv(out / "summary.csv")["status"]) == {"done"}
        assert (out / "points" / "phi0.45_rate10_friction" / "thermo.csv").stat().st_mtime_ns == stamp


def test_report_of_an_unfinished_sweep_says_it_is_a_sweep(tmp_path, capsys):
    (tmp_path / "points").mkdir()
    tiny_sweep_config().write(tmp_path / "sweep.toml")
    assert cli.main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "has no summary.json yet" in err and "--status" in err


def _boom(name):
    if name == "b":
        raise RuntimeError("b broke")


def test_the_executor_holds_descendants_and_runs_the_rest():
    """Tasks a -> a1 and b -> b1 -> b11, c: b fails; b1 and b11 are held, a, a1 and c run (in process)."""
    tasks = [(n, p, (n,)) for n, p in [("a", None), ("b", None), ("c", None), ("a1", "a"), ("b1", "b"),
                                       ("b11", "b1")]]
    seen = []
    got = run_tasks(tasks, _boom, 1, lambda name, exc: f"{name}: {exc}", lambda n, o: seen.append(n))
    assert got == {"a": Outcome("done"), "a1": Outcome("done"), "b": Outcome("failed", "b: b broke"),
                   "b1": Outcome("held", "its parent b failed"), "b11": Outcome("held", "its parent b1 held"),
                   "c": Outcome("done")}
    assert seen == ["a", "a1", "b", "b1", "b11", "c"]
