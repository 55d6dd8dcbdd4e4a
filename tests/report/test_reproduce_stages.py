"""``ehsa_jax.report`` and ``ehsa-jax reproduce``: one quick run through ``cli.main``, every
figure and table, report.md / report.json, reuse on a re-run, re-runs when an argument changes,
bad input. The reuse machinery is also tested on cheap fake stages.

The quick run is computed once per test session, also under pytest-xdist: the first worker
that needs it computes it under a file lock in the session's shared temporary folder, every
other worker copies the finished folder (the reuse tests then work on their own copy)."""

import contextlib
import fcntl
import io
import json
import os
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from ehsa_jax import report
from ehsa_jax.cli import main
from ehsa_jax.report import Context, Entry, Stage
from ehsa_jax.report._cutoff import run_study
from ehsa_jax.solve import xla_options

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
STAGE_NAMES = ["static", "road", "wk", "cutoff", "calibration", "sensitivity", "design", "suspension"]
EXPECTED = {
    "static": ["static.png", "static_corners.csv", "static_corners.json", "fig12_check.csv", "fig12_check.json"],
    "road": ["road.png", "road_psd_ratio.png", "road_psd_bands.csv", "road_psd_bands.json", "road_profile.csv"],
    "wk": ["wk.png", "wk_deviation.png", "wk_table.csv", "wk_table.json"],
    "cutoff": [
        "table10/cutoff.png", "table10/break_probability.png", "table10/cutoff.csv", "table10/cutoff.json",
        "table10/cutoff_seeds.csv", "table10/break_probability.csv", "table10_vs_report.csv", "table10_vs_report.json",
        "fig20_21/power_front_vs_roughness.png", "fig20_21/power_rear_vs_roughness.png", "fig20_21/sweep.csv",
        "fig20_21/sweep.json", "fig22/power_vs_speed.png", "fig22/sweep.csv", "fig22/sweep.json",
    ],
    "calibration": ["calibration.png", "calibration.json", "calibration_seeds.csv"],
    "sensitivity": ["sensitivity.png", "sensitivity.json", "sensitivity.csv", "sweeps.md", "sweeps.json"]
    + [f"fig{k}.{ext}" for k in range(23, 28) for ext in ("png", "json")],
    "design": ["design.png", "design.json", "design_scan.csv"],
    "suspension": ["suspension.png", "suspension.csv", "suspension.json"],
}
STAGE_LINE = re.compile(r"^reproduce \[(\d+)/(\d+)\] (\w+): (reused|[\d.]+ s)")
QUICK_XLA = {"xla_backend_optimization_level": 1}
"""The quick run's XLA options: level 1 compiles its programs about as fast as the suite's level 0
and runs them about as fast as the default level 2 (its Monte Carlo and derivative programs run
longer than they compile at level 0 and compile longer than they run at level 2): 61-65 s for the
run on a cold cache against 67-72 s at level 2 (one process alone, 2026-12-25)."""
REFERENCE_WK = Path(__file__).resolve().parents[2] / "shared" / "reference" / "iso2631_wk_table.csv"
if not REFERENCE_WK.exists():
    REFERENCE_WK = Path("/work/shared/reference/iso2631_wk_table.csv")


def _main(argv):
    """ehsa-jax main with stdout and stderr captured: (status, stdout, stderr, wall seconds)."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue(), time.perf_counter() - t0


def _stage_lines(stderr: str) -> dict:
    return {m.group(3): m.group(4) for m in (STAGE_LINE.match(ln) for ln in stderr.splitlines()) if m}


@pytest.fixture(scope="session")
def quick(tmp_path_factory):
    """(folder, stdout, stderr, wall s) of one ``reproduce --quick`` run, shared by the xdist workers."""
    root = tmp_path_factory.getbasetemp()
    shared = root.parent if root.name.startswith("popen-gw") else root  # the folder every worker sees
    done = shared / "reproduce_quick.json"
    with open(shared / "reproduce_quick.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one worker computes, the others wait and copy
        if not done.is_file():
            out = shared / "reproduce_quick" / "report"
            out.parent.mkdir(exist_ok=True)
            with xla_options(QUICK_XLA):
                rc, stdout, stderr, wall = _main(["reproduce", "--quick", "--out", str(out)])
            done.write_text(json.dumps(dict(rc=rc, out=str(out), stdout=stdout, stderr=stderr, wall=wall, pid=os.getpid())))
    run = json.loads(done.read_text())
    assert run["rc"] == 0, run["stderr"]  # (a failed run fails every test that needs it, computed once)
    if run["pid"] == os.getpid():  # this process computed it
        return Path(run["out"]), run["stdout"], run["stderr"], run["wall"]
    out = root / "reproduce_quick_copy" / "report"
    shutil.copytree(run["out"], out)  # copy2: keeps the modification times
    stdout = run["stdout"].replace(run["out"], str(out))
    return out, stdout, run["stderr"], run["wall"]


# --------------------------------------------------------------------------------------
# the quick run


def test_quick_run_writes_every_figure_and_table(quick):
    out = quick[0]
    for stage, names in EXPECTED.items():
        for name in names:
            path = out / stage / name
            assert path.is_file(), path
            data = path.read_bytes()
            if name.endswith(".png"):
                assert data[:8] == PNG_MAGIC, path
                assert len(data) > 10_000, (path, len(data))  # a drawn figure, not an empty canvas
            elif name.endswith(".csv"):
                lines = data.decode().splitlines()
                assert len(lines) >= 2 and "," in lines[0], path
            elif name.endswith(".md"):
                assert data.decode().count("\n|") >= 3, path  # a markdown table
            else:
                assert json.loads(data), path
        done = json.loads((out / stage / "done.json").read_text())
        assert done["stage"] == stage and done["entries"] and "args" in done
    assert not list(out.rglob("*.tmp")), "atomic writes leave no temporary files"


def test_report_md_lists_every_stage_and_figure(quick):
    out, stdout = quick[0], quick[1]
    assert stdout.strip().splitlines()[-1] == str(out / "report.md")
    md = (out / "report.md").read_text()
    for stage in STAGE_NAMES:
        assert re.search(rf"^## \d+\. .*\(`{stage}`\)$", md, re.M), stage
    for stage, names in EXPECTED.items():
        for name in names:
            rel = f"{stage}/{name}"
            if name.endswith(".png"):
                assert re.search(rf"!\[[^\]]*\]\({re.escape(rel)}\)", md), rel
            else:
                assert f"]({rel})" in md, rel
    assert md.count("| quantity | report | ehsa-jax | why they differ |") == len(STAGE_NAMES)
    headings = [m.group(1) for m in re.finditer(r"^## \d+\. .*\(`(\w+)`\)$", md, re.M)]
    assert headings == STAGE_NAMES


def _entries(doc, stage):
    return next(s for s in doc["stages"] if s["name"] == stage)["entries"]


def _find(entries, text):
    hits = [e for e in entries if text in e["title"]]
    assert len(hits) == 1, (text, [e["title"] for e in entries])
    return hits[0]


def test_report_json_has_report_and_our_values(quick):
    out = quick[0]
    doc = json.loads((out / "report.json").read_text())
    assert [s["name"] for s in doc["stages"]] == STAGE_NAMES and doc["quick"] is True
    for s in doc["stages"]:
        assert s["entries"] and s["figures"]
        for e in s["entries"]:
            assert set(e) >= {"title", "report", "ours", "why", "unit", "files"}
            assert e["ours"] is not None, e
            assert all((out / f).is_file() for f in e["files"]), e
    static = _entries(doc, "static")
    heave = _find(static, "body heave")
    assert heave["report"] == 0.25 and heave["ours"] == pytest.approx(0.25, abs=1e-9)
    assert _find(static, "body roll")["ours"] == pytest.approx(0.5 / 1.62, rel=1e-9)
    road = _find(_entries(doc, "road"), "road PSD / ISO 8608 over")
    assert road["report"] == 1.0 and 0.85 < road["ours"] < 1.15
    wk = _entries(doc, "wk")
    assert _find(wk, "iso2631")["ours"] < 0.5  # %: the standard's filter reproduces its table
    assert 2.0 < _find(wk, "0.2-31.5 Hz")["ours"] < 8.0  # eq. (17): "within about 5 %"
    cutoff = _entries(doc, "cutoff")
    gd_rows = [e for e in cutoff if "cut-off Gd(n0)" in e["title"]]
    assert len(gd_rows) == 8
    row60 = _find(cutoff, "60 km/h: cut-off Gd(n0)")
    assert row60["report"].startswith("92 (B)") and row60["why"]
    ours60 = float(row60["ours"].split()[0])
    assert 20 < ours60 < 150  # 1e-6 m^3 (51 for 256 seeds x 100 s; higher for short runs: 92 for --quick's 4 x 4 s)
    assert "xi" in _find(cutoff, "binding constraint")["ours"]
    cal = _entries(doc, "calibration")
    gd = _find(cal, "roughness Gd(n0)")
    assert gd["report"] == 6.4e-6 and 4e-6 < gd["ours"] < 12e-6 and gd["ours_sem"] > 0
    assert _find(cal, "ISO 8608 class")["ours"] == "A"
    assert _find(cal, "RMS power")["report"] == 8.3
    sens = _entries(doc, "sensitivity")
    from ehsa_jax.report import REPORT_QUOTES

    quotes = [e for e in sens if e["title"].startswith("Fig. 2")]
    assert len(quotes) == len(REPORT_QUOTES) and all(e["ours_sem"] > 0 for e in quotes)
    assert all(e["why"].startswith("AD tangent ") for e in quotes)
    xi25 = _find(sens, "body_mass x 0.67): xi_rms [front]")
    assert xi25["report"] == 1.45 and 1.2 < xi25["ours"] < 1.7  # lighter body: worse road holding
    p23 = _find(sens, "tyre_rate_front x 1.4): power_mean_W [front]")
    assert 1.25 < p23["ours"] < 1.5  # P roughly proportional to the tyre rate
    assert 0.8 < _find(sens, "d ln P[front] / d ln Gd")["ours"] < 1.2
    assert "tyre_rate" in _find(sens, "largest |elasticity|")["ours"]
    des = _entries(doc, "design")
    assert 0.05 * 0.999 <= _find(des, "optimum external load resistance")["ours"] <= 20.0 * 1.001
    assert _find(des, "electrical power per damper")["ours"] > 0
    for k in ("awz_m_s2[CoG]", "xi_rms[front]", "xi_rms[rear]"):
        c = _find(des, k + " at the optimum")
        assert c["ours"] <= c["report"]  # within its limit
    side = json.loads((out / "cutoff" / "table10_vs_report.json").read_text())
    assert [r["speed_kmh"] for r in side["rows"]] == list(report.REPORT_SPEEDS_KMH)
    assert side["rows"][3]["report_gd_iso_m3"] == pytest.approx(2 * 92e-6)


def test_suspension_stage_physics(quick):
    """Each addition alone, on common seeds: c_t takes a share of the input, so the damper power
    falls (the tyre still sets the input: a few %); friction dissipates (a loss of its own) and
    lowers the damper power; stops that are never reached change nothing (power and cut-off);
    a mildly progressive tyre changes the power by well under 5 %."""
    rows = {r["variant"]: r for r in json.loads((quick[0] / "suspension" / "suspension.json").read_text())["rows"]}
    base = rows["base"]
    assert base["power_front_W"] > 5 * base["power_front_sem_W"] > 0
    sem = lambda r: np.hypot(r["power_front_sem_W"], base["power_front_sem_W"])  # noqa: E731
    td, fr, st, pt = rows["tyre damping"], rows["friction"], rows["stops"], rows["progressive tyre"]
    assert base["power_front_W"] - td["power_front_W"] > 3 * sem(td) and td["power_change_pct"] > -15
    assert base["power_front_W"] - fr["power_front_W"] > 3 * sem(fr) and fr["loss_friction_front_W"] > 0
    assert base["loss_friction_front_W"] == 0 and base["stop_force_max_N"] == 0
    assert st["stop_force_max_N"] == 0  # class B: the stops are not reached
    assert abs(st["power_front_W"] - base["power_front_W"]) < 1e-6 * base["power_front_W"]
    for key in ("gd_cutoff_ratio_40kmh", "gd_cutoff_ratio_100kmh"):
        assert abs(st[key] - 1.0) < 1e-9 and np.isfinite(td[key]) and np.isfinite(fr[key])
    assert abs(pt["power_change_pct"]) < 5


def test_progress_one_line_per_stage(quick):
    stderr = quick[2]
    lines = _stage_lines(stderr)
    assert list(lines) == STAGE_NAMES
    assert all(v.endswith(" s") for v in lines.values())  # computed, with the elapsed time
    assert "cutoff [" in stderr and "sweep [" in stderr  # the studies' progress bars


def test_rerun_reuses_every_stage(quick, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(quick[0], out)  # copy2: keeps the modification times
    stamps = {s: (out / s / "done.json").stat().st_mtime_ns for s in STAGE_NAMES}
    rc, stdout, stderr, wall = _main(["reproduce", "--quick", "--no-progress", "--out", str(out)])
    assert rc == 0, stderr
    lines = _stage_lines(stderr)
    assert list(lines) == STAGE_NAMES and set(lines.values()) == {"reused"}
    assert wall < 15.0 and wall < quick[3] / 3
    assert {s: (out / s / "done.json").stat().st_mtime_ns for s in STAGE_NAMES} == stamps
    assert "_reused" in (out / "report.md").read_text()
    assert json.loads((out / "report.json").read_text())["stages"][0]["reused"] is True


def test_changed_seeds_rerun_the_affected_stages(quick, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(quick[0], out)
    saved = list(report.STAGES)
    report.STAGES[3:] = []  # static, road, wk: cheap
    try:
        _changed_seeds_rerun(out)
    finally:
        report.STAGES[:] = saved


def _changed_seeds_rerun(out):
    rc, _, stderr, _ = _main(["reproduce", "--quick", "--no-progress", "--seeds", "2", "--out", str(out)])
    assert rc == 0, stderr
    lines = _stage_lines(stderr)
    assert lines["static"] == "reused" and lines["wk"] == "reused"
    assert lines["road"] != "reused"  # road profiles depend on the number of seeds
    assert json.loads((out / "road" / "done.json").read_text())["args"]["seeds"] == 2
    (out / "static" / "static.png").unlink()  # a listed file is gone: the stage runs again
    rc, _, stderr, _ = _main(["reproduce", "--quick", "--no-progress", "--seeds", "2", "--out", str(out)])
    assert rc == 0 and _stage_lines(stderr) == {"static": _stage_lines(stderr)["static"], "road": "reused", "wk": "reused"}
    assert _stage_lines(stderr)["static"] != "reused" and (out / "static" / "static.png").is_file()


def test_stage_args_follow_the_options(quick):
    import ehsa_jax as ej

    car = ej.sunswift_vii("table")
    a, b = (Context(out=quick[0], quick=True, vehicle=car, seeds=s) for s in (None, 7))
    full = Context(out=quick[0], quick=False, vehicle=car)
    heavier = Context(out=quick[0], quick=True, vehicle=ej.sunswift_vii("linear"))
    by_name = {s.name: s for s in report.STAGES}
    for name in ("road", "cutoff", "calibration", "sensitivity", "design"):
        assert by_name[name].args(a) != by_name[name].args(b), name
        assert by_name[name].args(a) != by_name[name].args(full), name
    for name in ("static", "wk"):
        assert by_name[name].args(a) == by_name[name].args(b) == by_name[name].args(full), name
    assert by_name["cutoff"].args(a) != by_name["cutoff"].args(heavier)  # other dampers
    sens = by_name["sensitivity"].args(full)
    assert sens["seeds"] == 64 and sens["sweep_seeds"] == 16 and sens["duration_s"] == 50.0
    assert set(sens["vehicles"]) == {"table", "linear"}  # Fig. 27 uses the linear dampers
    des = by_name["design"].args(full)
    assert des["seeds"] == 4 and des["duration_s"] == 10.0 and des["dtype"] == "float64" and des["control_variate"]
    assert not by_name["design"].args(a)["control_variate"]  # --quick: plain
    cal = by_name["calibration"].args(full)
    assert cal["seeds"] == 16 and cal["duration_s"] == 100.0 and cal["control_variate"]
    cut = by_name["cutoff"].args(full)
    assert cut["seeds"] == 256 and cut["duration_s"] == 100.0 and cut["speeds_kmh"] == list(report.REPORT_SPEEDS_KMH)


# --------------------------------------------------------------------------------------
# bad input, help


@pytest.mark.parametrize("argv, expected", [
    (["--out", "FILE"], "--out"),
    (["--out", "NOPARENT/x/y"], "does not exist"),
    (["--out", "DIR", "--seeds", "0"], "--seeds"),
    (["--out", "DIR", "--vehicle", "missing.toml"], "--vehicle"),
])
def test_bad_input_exit_2_one_line(argv, expected, tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    argv = [str(f) if a == "FILE" else str(tmp_path / "nope" / a[9:]) if a.startswith("NOPARENT") else
            str(tmp_path / "dir") if a == "DIR" else a for a in argv]
    assert main(["reproduce", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err and "Traceback" not in err
    assert not (tmp_path / "dir").exists()  # nothing is created on bad input


def test_help_lists_the_stages(capsys):
    assert main(["reproduce", "--help"]) == 0
    text = capsys.readouterr().out
    for name in STAGE_NAMES:
        assert f"{name} = " in text
    assert "--quick" in text and "--seeds" in text


def test_wk_table_is_the_reference_table():
    ref = np.loadtxt(REFERENCE_WK, delimiter=",", comments="#", skiprows=2)
    np.testing.assert_array_equal(np.asarray(report.ISO2631_WK_TABLE), ref)


# --------------------------------------------------------------------------------------
# the reuse machinery on fake stages (no simulation)


def _fake_stage(name, calls, fail=False):
    def run(ctx):
        calls.append(name)
        if fail:
            raise RuntimeError("boom")
        path = ctx.folder / "x.csv"
        path.write_text("a,b\n1,2\n")
        return [Entry(f"{name} value", 1.0, 1.5, "because", "m", 0.1, (ctx.rel(path),))]

    return Stage(name, f"title {name}", run, lambda ctx: dict(seeds=ctx.n_seeds(10, 2)))


def test_reuse_rerun_and_interrupted_stage(tmp_path):
    calls, log = [], []
    ctx = Context(out=tmp_path, quick=True, log=log.append)
    stages = [_fake_stage("one", calls), _fake_stage("two", calls)]
    recs = report.run_stages(ctx, stages)
    assert calls == ["one", "two"] and [r["reused"] for r in recs] == [False, False]
    report.run_stages(ctx, stages)
    assert calls == ["one", "two"] and all("reused" in ln for ln in log[2:])
    report.run_stages(Context(out=tmp_path, quick=False, log=log.append), stages)  # other args
    assert calls == ["one", "two", "one", "two"]
    # a stage that fails leaves no done.json: the next run computes it again
    with pytest.raises(RuntimeError):
        report.run_stages(ctx, [_fake_stage("one", calls, fail=True)])
    assert not (tmp_path / "one" / "done.json").exists()
    recs = report.run_stages(ctx, stages)
    assert [r["reused"] for r in recs] == [False, False]
    md, js = report.write_report(ctx, recs, "cmd")
    text = md.read_text()
    assert "| one value (m) | 1 | 1.50 ± 0.10 | because |" in text and "[x.csv](one/x.csv)" in text
    doc = json.loads(js.read_text())
    assert doc["stages"][0]["entries"][0] == dict(title="one value", report=1.0, ours=1.5, why="because", unit="m",
                                                  ours_sem=0.1, files=["one/x.csv"])


def test_study_folder_of_other_arguments_is_replaced(tmp_path):
    from ehsa_jax.studies import StudyError

    folder = tmp_path / "table10"
    folder.mkdir()
    (folder / "study.json").write_text("{}")
    (folder / "stale.csv").write_text("old")
    tries = []

    def run(d):
        tries.append(d)
        if (d / "study.json").exists():
            raise StudyError("holds a study with other arguments")
        d.mkdir(parents=True, exist_ok=True)
        return "ran"

    assert run_study(run, folder) == "ran" and len(tries) == 2
    assert not (folder / "stale.csv").exists()
    tries.clear()
    with pytest.raises(StudyError):  # not a study folder: never deleted
        run_study(lambda d: (_ for _ in ()).throw(StudyError("x")), tmp_path / "other")
