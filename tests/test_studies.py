"""The studies (ehsa_jax.studies, ehsa_jax.cli_studies): cut-off search, break probability,
sweeps, resumable chunk files, device/batch independence, the CLI.

Runs are small (a few seeds x 5 s x 3 speeds) and share compilations where they can.
"""

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.cli import _main as cli
from ehsa_jax.cli import _studies as cli_studies
from ehsa_jax.studies import _studies as studies
from ehsa_jax.road import classify

SPEEDS = np.array([20.0, 60.0, 140.0]) / 3.6
SMALL = dict(duration=5.0, dtype="float64", progress=False, batch_size=12)
WIDTH = 12  # every in-process run uses batches of 12 columns (3 speeds x 4 seeds): one compilation
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
REPO = Path(__file__).resolve().parents[1]


def _margin(car, speeds, gds, seeds, **kw):
    """m and the constraint simulate reports for columns (speed_i, gd_i, seed_i)."""
    kw = {k: v for k, v in dict(SMALL, **kw).items() if k != "progress"}
    metrics, violation, _ = studies._simulate_columns(car, speeds, gds, seeds, kw, WIDTH)
    return np.max(studies.margins(metrics, car), axis=-1), violation


@pytest.fixture(scope="module")
def table_car():
    return ej.sunswift_vii("table")


@pytest.fixture(scope="module")
def study(table_car, tmp_path_factory):
    out = tmp_path_factory.mktemp("cutoff")
    res = studies.cutoff_study(table_car, SPEEDS, seeds=8, chunk_seeds=4, out=out, **SMALL)
    return res, out


# --------------------------------------------------------------------------------------
# the search on synthetic margins (no simulation)


def _search(f, x_start, tol=0.01, slope0=0.5, max_iter=30):
    xs, ys = [], []
    while True:
        x, status = studies.next_log_gd(xs, ys, tol=tol, x_start=x_start, slope0=slope0, max_iter=max_iter)
        if x is None:
            return xs, ys, status
        xs.append(x)
        ys.append(f(x))


@pytest.mark.parametrize("slope", [0.3, 0.5, 0.56, 0.8, 1.5])
@pytest.mark.parametrize("start", [-3.0, 0.0, 2.5])
def test_search_brackets_power_laws(slope, start):
    root = math.log(50e-6)  # x = log Gd
    xs, ys, status = _search(lambda x: slope * (x - root), root + start)
    assert status == "converged"
    lo, hi = studies._bracket(xs, ys)
    assert ys[lo] < 0 <= ys[hi] and xs[hi] - xs[lo] <= math.log(1.01) + 1e-12
    assert xs[lo] < root <= xs[hi]
    assert len(xs) <= (3 if slope == 0.5 else 8)  # sqrt law: start, exact Newton step, closing step


def test_search_with_kinks_noise_and_failures():
    rng = np.random.default_rng(1)
    for trial in range(200):
        root = rng.uniform(math.log(1e-6), math.log(1e-3))
        s1, s2 = rng.uniform(0.3, 0.8, 2)
        kink = root + rng.uniform(-0.3, 0.3)
        blow = root + rng.uniform(0.5, 3.0)  # runs above this Gd "fail" (non-finite state)

        def f(x):
            if x > blow:
                return math.inf
            y = s1 * (x - kink) if x < kink else s2 * (x - kink)
            return y - (s1 * (root - kink) if root < kink else s2 * (root - kink))

        xs, ys, status = _search(f, root + rng.uniform(-4, 4), tol=0.01)
        assert status == "converged", (trial, xs, ys)
        lo, hi = studies._bracket(xs, ys)
        assert ys[lo] < 0 <= ys[hi] and xs[hi] - xs[lo] <= math.log(1.01) + 1e-12
        assert len(xs) <= 14


def test_search_limits_and_non_monotone():
    # never broken: stops at the upper bound; always broken: at the lower bound
    x0 = math.log(50e-6)
    xs, ys, status = _search(lambda x: -1.0, x0)
    assert status == "no_break" and math.isclose(max(xs), math.log(studies.GD_MAX_M3))
    xs, ys, status = _search(lambda x: 1.0, x0)
    assert status == "broken_at_min" and math.isclose(min(xs), math.log(studies.GD_MIN_M3))
    # a safe point above a broken one (m not monotone) is ignored: the bracket stays below the break
    xs, ys = [x0 - 1.0, x0 + 1.0, x0 + 2.0], [-0.5, 0.5, -0.1]
    lo, hi = studies._bracket(xs, ys)
    assert (lo, hi) == (0, 1)
    x, _ = studies.next_log_gd(xs, ys, tol=0.01, x_start=x0)
    assert x0 - 1.0 < x < x0 + 1.0
    # max_iter is respected
    xs, ys, status = _search(lambda x: 0.5 * (x - x0), x0 + 5.0, tol=1e-6, max_iter=2)
    assert status == "max_iter" and len(xs) == 2


# --------------------------------------------------------------------------------------
# the cut-off study


def test_margin_broken_iff_simulate_reports_a_violation(table_car):
    gds = np.array([10e-6, 40e-6, 80e-6, 160e-6, 320e-6, 640e-6])
    sp = np.repeat(SPEEDS, gds.size)
    gg = np.tile(gds, SPEEDS.size)
    m, viol = _margin(table_car, sp, gg, np.arange(sp.size) % 3)
    assert np.any(m >= 1) and np.any(m < 1)
    np.testing.assert_array_equal(m >= 1.0, viol != "none")


def test_cutoff_brackets_each_seed(table_car, study):
    """m(Gd*) < 1 <= m(Gd* (1 + tol)) for every seed and speed, in independent simulations."""
    res, _ = study
    assert res.complete and np.all(res.valid)
    tol = res.tol
    sp = np.repeat(SPEEDS, res.seeds.size)
    seeds = np.tile(res.seeds, SPEEDS.size)
    g = res.gd_cutoff.ravel()
    m_lo, _ = _margin(table_car, sp, g, seeds)
    m_hi, _ = _margin(table_car, sp, g * (1 + tol), seeds)
    assert np.all(m_lo < 1.0) and np.all(m_hi >= 1.0)
    np.testing.assert_allclose(m_lo, res.margin_lo.ravel(), rtol=1e-12)  # same numbers as in the search
    assert np.all(res.gd_broken <= res.gd_cutoff * (1 + tol) * (1 + 1e-12))
    assert np.all((res.gd_cutoff <= res.gd_root) & (res.gd_root <= res.gd_broken))
    assert np.all(res.n_sims <= 6) and res.sims_per_column() < 4.5
    rows = res.summary()
    assert [r["speed_kmh"] for r in rows] == pytest.approx([20, 60, 140])
    for i, r in enumerate(rows):
        g = res.gd_cutoff[i]
        assert r["gd_cutoff_mean_m3"] == pytest.approx(g.mean()) and r["gd_cutoff_p50_m3"] == pytest.approx(np.median(g))
        assert r["gd_cutoff_p5_m3"] <= r["gd_cutoff_p50_m3"] <= r["gd_cutoff_p95_m3"]
        assert r["iso_class"] == classify(r["gd_cutoff_mean_m3"])
        assert sum(r["binding_counts"].values()) == 8 and r["binding"] == "xi"  # the report: always xi
        front, rear = res.power_axles()
        assert r["power_front_W"] == pytest.approx(front[i].mean()) and r["power_rear_W"] == pytest.approx(rear[i].mean())
        assert r["power_front_sem_W"] == pytest.approx(front[i].std(ddof=1) / math.sqrt(8))
        assert r["report"]["gd_max_iso_m3"] == pytest.approx(2 * r["report"]["gd_max_m3"])
    # the cut-off falls with speed (the road velocity intensity grows like Gd u)
    assert rows[0]["gd_cutoff_mean_m3"] > rows[1]["gd_cutoff_mean_m3"] > rows[2]["gd_cutoff_mean_m3"]


def test_linear_vehicle_converges_in_three_simulations_to_the_sqrt_law():
    car = ej.sunswift_vii("linear")
    g0 = 64e-6
    res = studies.cutoff_study(car, SPEEDS, seeds=8, chunk_seeds=4, gd_start=g0, **SMALL)
    assert np.all(res.valid) and np.all(res.n_sims <= 3)
    sp = np.repeat(SPEEDS, 8)
    m0, _ = _margin(car, sp, np.full(sp.size, g0), np.tile(res.seeds, 3))
    # m scales with sqrt(Gd) exactly, so the cut-off is Gd0 / m(Gd0)^2
    root = g0 / m0**2
    np.testing.assert_allclose(res.gd_root.ravel(), root, rtol=1e-9)
    # (the Newton step from Gd0 lands on the root itself, to rounding)
    assert np.all(res.gd_cutoff.ravel() <= root * (1 + 1e-9)) and np.all(res.gd_broken.ravel() >= root * (1 - 1e-9))
    # chunk 1 started from chunk 0's median cut-off with its slope (0.5 here)
    np.testing.assert_allclose(res.calibration["slope0"], 0.5, rtol=1e-6)


def test_margin_is_monotone_in_gd(table_car, study):
    """The probability view reads P(broken | Gd) off the per-seed cut-offs: that needs m
    non-decreasing in Gd, checked here on a fine grid around the cut-off of a few seeds."""
    res, _ = study
    factors = np.geomspace(0.6, 1.6, 15)
    for i in range(SPEEDS.size):
        for j in range(2):
            g = res.gd_root[i, j] * factors
            m, _ = _margin(table_car, np.full(g.size, SPEEDS[i]), g, np.full(g.size, res.seeds[j]))
            assert np.all(np.diff(m) > 0), (i, j, m)


def test_break_probability_is_the_distribution_of_cutoffs(table_car, study):
    res, _ = study
    grid = np.geomspace(5e-6, 1e-3, 200)
    p, lo, hi, n = res.break_probability(grid)
    assert np.all((p >= 0) & (p <= 1)) and np.all(np.diff(p, axis=1) >= 0)
    assert np.all(p[:, 0] == 0) and np.all(p[:, -1] == 1) and np.all(n == 8)
    assert np.all((lo <= p) & (p <= hi))
    # the same seeds simulated directly on a grid break exactly as the cut-offs say
    gds = np.array([20e-6, 35e-6, 60e-6, 90e-6, 150e-6, 250e-6])
    sweep = studies.sweep_study(table_car, SPEEDS, gds, seeds=8, chunk_seeds=8, **SMALL)
    direct, *_ = sweep.break_probability()
    from_cutoffs, *_ = res.break_probability(gds)
    inside = np.any((res.gd_cutoff[..., None] < gds) & (gds <= res.gd_broken[..., None]), axis=1)
    assert np.sum(~inside) >= 12
    np.testing.assert_array_equal(direct[~inside], from_cutoffs[~inside])


def test_study_folder_resume_and_mismatch(table_car, study, tmp_path):
    res, out = study
    assert sorted(p.name for p in (out / "chunks").iterdir()) == ["chunk_00000.npz", "chunk_00001.npz"]
    meta = json.loads((out / "study.json").read_text())
    assert meta["args"]["tol"] == 0.01 and meta["args"]["n_seeds"] == 8
    again = studies.cutoff_study(table_car, SPEEDS, seeds=8, chunk_seeds=4, out=out, **SMALL)
    assert again.run["simulate_calls"] == 0 and again.run["chunks_computed"] == 0  # nothing recomputed
    for k in res.data:
        np.testing.assert_array_equal(again.data[k], res.data[k], err_msg=k)
    with pytest.raises(studies.StudyError, match="tol"):
        studies.cutoff_study(table_car, SPEEDS, seeds=8, chunk_seeds=4, out=out, tol=0.02, **SMALL)
    with pytest.raises(studies.StudyError, match="n_seeds"):
        studies.cutoff_study(table_car, SPEEDS, seeds=9, chunk_seeds=4, out=out, **SMALL)
    with pytest.raises(studies.StudyError, match="vehicle"):
        studies.cutoff_study(ej.sunswift_vii("linear"), SPEEDS, seeds=8, chunk_seeds=4, out=out, **SMALL)
    # a chunk file of another study is refused, and so are chunk files without study.json
    other = tmp_path / "other"
    (other / "chunks").mkdir(parents=True)
    (other / "chunks" / "chunk_00000.npz").write_bytes((out / "chunks" / "chunk_00000.npz").read_bytes())
    with pytest.raises(studies.StudyError, match="no study.json"):
        studies.cutoff_study(table_car, SPEEDS, seeds=8, chunk_seeds=4, out=other, **SMALL)
    (other / "study.json").write_text(json.dumps({"args": studies._Folder(other, {"x": 1}).args}))
    with pytest.raises(studies.StudyError):
        studies.cutoff_study(table_car, SPEEDS, seeds=8, chunk_seeds=4, out=other, **SMALL)
    # a corrupt (truncated) chunk file is detected, never silently used
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "study.json").write_bytes((out / "study.json").read_bytes())
    (bad / "chunks").mkdir()
    whole = (out / "chunks" / "chunk_00000.npz").read_bytes()
    (bad / "chunks" / "chunk_00000.npz").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(studies.StudyError, match="corrupt"):
        studies.cutoff_study(table_car, SPEEDS, seeds=8, chunk_seeds=4, out=bad, **SMALL)
    # no temporary files are left behind
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_outputs_written(study, tmp_path):
    res, _ = study
    written = studies.write_cutoff_outputs(res, tmp_path)
    names = {p.name for p in written}
    assert names == {"cutoff.json", "cutoff.csv", "cutoff_seeds.csv", "break_probability.csv", "cutoff.png",
                     "break_probability.png"}
    doc = json.loads((tmp_path / "cutoff.json").read_text())
    assert doc["complete"] and len(doc["speeds"]) == 3 and doc["sims_per_column"] == pytest.approx(res.sims_per_column())
    lines = (tmp_path / "cutoff.csv").read_text().splitlines()
    assert lines[0].split(",") == list(studies.CUTOFF_CSV_COLUMNS) and len(lines) == 4
    assert len((tmp_path / "cutoff_seeds.csv").read_text().splitlines()) == 1 + 3 * 8
    assert (tmp_path / "cutoff.png").read_bytes()[:8] == PNG_MAGIC


def test_report_table10_is_packaged():
    rows = studies.report_table10()
    assert [r["speed_kmh"] for r in rows] == list(studies.REPORT_SPEEDS_KMH)
    assert rows[0]["gd_max_m3"] == pytest.approx(416e-6) and rows[3]["power_front_W"] == pytest.approx(74.94)
    assert cli_studies.REPORT_SPEEDS_KMH == studies.REPORT_SPEEDS_KMH


def test_progress_bar():
    import io

    s = io.StringIO()
    bar = studies.Progress(4, 1, label="cutoff", stream=s)
    assert "1/4 chunks" in s.getvalue() and "ETA --" in s.getvalue()
    bar.t0 -= 10.0
    bar.update(2)  # one chunk in 10 s, two to go
    last = s.getvalue().splitlines()[-1]
    assert "2/4 chunks" in last and "ETA 20s" in last and "#" in last
    bar.update(4)
    assert "ETA 0s" in s.getvalue().splitlines()[-1]


# --------------------------------------------------------------------------------------
# sweep


def test_sweep_power_grows_like_gd_and_speed(table_car, tmp_path):
    gds = np.array([8e-6, 16e-6])
    res = studies.sweep_study(table_car, SPEEDS, gds, seeds=4, chunk_seeds=2, out=tmp_path / "s", **SMALL)
    assert res.complete and res.run["chunks_computed"] == 2
    (pf, pf_se), (pr, pr_se) = res.axle_stats()
    assert np.all(pf > 0) and np.all(pf_se > 0) and np.all(pr > 0)
    ratio = pf[:, 1] / pf[:, 0]
    assert np.all(np.abs(ratio - 2.0) < 0.15)  # nearly linear in Gd on smooth roads
    k, r2 = res.speed_fits()["front"]
    assert np.all(r2 > 0.98)  # proportional to speed (Fig. 22)
    kt = float(table_car.tyre_rate_front)  # the quarter-car law is the right order of magnitude
    assert np.all(np.abs(k / (studies.quarter_car_power(1.0, gds, kt)) - 1) < 0.5)
    rows = res.rows()
    assert len(rows) == 6 and rows[0]["iso_class"] == "A" and rows[0]["p_broken"] == 0.0
    written = studies.write_sweep_outputs(res, tmp_path / "s")
    assert {p.name for p in written} >= {"sweep.json", "sweep.csv", "power_front_vs_roughness.png", "power_vs_speed.png"}


# --------------------------------------------------------------------------------------
# subprocesses: kill and resume, number of devices and batch size


RUN = """
import json, os, sys
import jax
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", os.environ["STUDY_TEST_CACHE"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
import numpy as np
import ehsa_jax as ej
from ehsa_jax.studies import _studies as studies
out, batch = sys.argv[1], int(sys.argv[2])
r = studies.cutoff_study(ej.sunswift_vii("table"), np.array([20.0, 60.0, 140.0]) / 3.6, seeds=6, chunk_seeds=2,
                         duration=5.0, dtype="float64", out=out, batch_size=batch, progress=False)
data = {k: np.asarray(v).tolist() for k, v in r.data.items() if k != "violation_hi"}
data["seeds"] = r.seeds.tolist()
print(json.dumps({"devices": jax.device_count(), "calls": r.run["simulate_calls"], "data": data}))
"""


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("jax-cache")


def _python(args, cache, devices=1, **kw):
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}", STUDY_TEST_CACHE=str(cache))
    return subprocess.Popen([sys.executable, "-c", RUN, *map(str, args)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO, **kw)


def _result(proc):
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def reference(tmp_path_factory, cache):
    return _result(_python([tmp_path_factory.mktemp("ref") / "study", 128], cache))


def _same(a, b):
    """Identical searches (every simulated Gd, count, status, binding); metrics to rounding
    (simulate's numbers agree to ~1e-15 relative across batch layouts, not bit for bit)."""
    assert a.keys() == b.keys()
    for k in a:
        x, y = np.asarray(a[k], dtype=float), np.asarray(b[k], dtype=float)
        if k in ("n_sims", "status", "binding", "non_monotone", "seeds"):
            np.testing.assert_array_equal(x, y, err_msg=k)
        else:
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=0, err_msg=k)


def test_results_do_not_depend_on_devices_or_batch_size(reference, cache, tmp_path):
    two = _result(_python([tmp_path / "study", 2], cache, devices=2))  # batches of 4 columns, not 6
    assert reference["devices"] == 1 and two["devices"] == 2
    _same(two["data"], reference["data"])


def test_killed_study_resumes_to_identical_results(reference, cache, tmp_path):
    out = tmp_path / "study"
    proc = _python([out, 128], cache)
    first = out / "chunks" / "chunk_00000.npz"
    t0 = time.time()
    while not first.exists() and proc.poll() is None and time.time() - t0 < 300:
        time.sleep(0.01)
    proc.kill()
    proc.communicate()
    done = sorted((out / "chunks").glob("chunk_*.npz"))
    assert first in done and len(done) < 3, done  # killed after the first chunk, before the last
    resumed = _result(_python([out, 128], cache))
    assert resumed["calls"] > 0
    _same(resumed["data"], reference["data"])


DISTRIBUTED = """
import json, os, sys
import jax
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", os.environ["STUDY_TEST_CACHE"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
port, pid, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
jax.distributed.initialize(coordinator_address=f"localhost:{port}", num_processes=2, process_id=pid,
                           initialization_timeout=120)
import numpy as np
import ehsa_jax as ej
from ehsa_jax.studies import _studies as studies
from jax.experimental import multihost_utils
car = ej.sunswift_vii("table")
speeds = np.array([20.0, 60.0, 140.0]) / 3.6
kw = dict(seeds=6, chunk_seeds=2, duration=5.0, dtype="float64", out=out, progress=False)
mine = studies.cutoff_study(car, speeds, process_index=jax.process_index(), process_count=jax.process_count(), **kw)
multihost_utils.sync_global_devices("every chunk written")
if jax.process_index() == 0:
    r = studies.cutoff_study(car, speeds, **kw)  # the merge: nothing left to simulate
    data = {k: np.asarray(v).tolist() for k, v in r.data.items() if k != "violation_hi"}
    data["seeds"] = r.seeds.tolist()
    print(json.dumps({"calls": r.run["simulate_calls"], "mine": mine.run["chunks_computed"], "data": data}))
jax.distributed.shutdown()
"""


def test_jax_distributed_processes_share_a_study(reference, cache, tmp_path):
    """docs/scale_out.md: two jax.distributed processes each take their chunks; the merge is
    the single-process result."""
    import socket

    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        port = sock.getsockname()[1]
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=1", STUDY_TEST_CACHE=str(cache))
    procs = [subprocess.Popen([sys.executable, "-c", DISTRIBUTED, str(port), str(i), str(tmp_path / "study")], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO) for i in (0, 1)]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err[-3000:]
    merged = json.loads(outs[0][0].strip().splitlines()[-1])
    assert merged["calls"] == 0 and 1 <= merged["mine"] < 3  # process 0: chunks 0 and 2
    _same(merged["data"], reference["data"])


# --------------------------------------------------------------------------------------
# command line


def _main(monkeypatch, argv):
    """cli.main with the study commands (wired here when cli.build_parser does not have them yet)."""
    original = cli.build_parser

    def build():
        parser = original()
        sub = next(a for a in parser._subparsers._group_actions if getattr(a, "choices", None) is not None)
        if "cutoff" not in sub.choices:
            cli_studies.add_parsers(sub)
        return parser

    monkeypatch.setattr(cli, "build_parser", build)
    monkeypatch.setenv(cli.CACHE_ENV, "off")
    return cli.main(argv)


TINY = ["--seeds", "4", "--chunk-seeds", "4", "--duration", "5", "--float64", "--no-progress", "--batch-size", "12"]


def test_cli_cutoff_and_sweep_write_files(monkeypatch, capsys, tmp_path):
    rc = _main(monkeypatch, ["cutoff", "--out", str(tmp_path / "c"), "--speeds-kmh", "20,60,140", *TINY])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "report Gd" in out and "simulations per seed and speed" in out
    for name in ("cutoff.json", "cutoff.csv", "cutoff_seeds.csv", "break_probability.csv", "cutoff.png", "break_probability.png"):
        assert (tmp_path / "c" / name).stat().st_size > 0, name
    doc = json.loads((tmp_path / "c" / "cutoff.json").read_text())
    assert doc["args"]["speeds_m_s"] == pytest.approx(list(SPEEDS), rel=1e-6) and doc["args"]["n_seeds"] == 4
    rc = _main(monkeypatch, ["sweep", "--out", str(tmp_path / "s"), "--speeds-kmh", "20,60", "--iso-classes", "A,B", *TINY])
    out, err = capsys.readouterr()
    assert rc == 0, err and "fit P = k u" in out
    for name in ("sweep.json", "sweep.csv", "power_front_vs_roughness.png", "power_rear_vs_roughness.png",
                 "power_vs_speed.png", "break_probability.png"):
        assert (tmp_path / "s" / name).read_bytes()[:1], name
    lines = (tmp_path / "s" / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 4 and lines[0].startswith("speed_kmh,gd_m3,iso_class")
    # same arguments: resumed (nothing to compute); other arguments: refused with exit 2
    rc = _main(monkeypatch, ["sweep", "--out", str(tmp_path / "s"), "--speeds-kmh", "20,60", "--iso-classes", "A,B", *TINY])
    assert rc == 0
    capsys.readouterr()
    rc = _main(monkeypatch, ["sweep", "--out", str(tmp_path / "s"), "--speeds-kmh", "20,80", "--iso-classes", "A,B", *TINY])
    out, err = capsys.readouterr()
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "other arguments" in err


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["cutoff", "--out", "{tmp}/x", "--speeds-kmh", "20,abc"], "--speeds-kmh"),
        (["cutoff", "--out", "{tmp}/x", "--speeds-kmh", "20,20"], "distinct"),
        (["cutoff", "--out", "{tmp}/x", "--tol", "0"], "--tol"),
        (["cutoff", "--out", "{tmp}/x", "--tol", "2"], "--tol"),
        (["cutoff", "--out", "{tmp}/x", "--seeds", "0"], "--seeds"),
        (["cutoff", "--out", "{tmp}/x", "--max-iter", "1"], "--max-iter"),
        (["cutoff", "--out", "{tmp}/x", "--gd-start", "1e-5,2e-5"], "--gd-start"),
        (["cutoff", "--out", "{tmp}/x", "--process-index", "2", "--process-count", "2"], "--process-index"),
        (["cutoff", "--out", "{tmp}/file.txt"], "not a folder"),
        (["cutoff", "--out", "{tmp}/no/such/dir"], "does not exist"),
        (["cutoff"], "--out"),
        (["cutoff", "--out", "{tmp}/x", "--vehicle", "{tmp}/missing.toml"], "--vehicle"),
        (["sweep", "--out", "{tmp}/x"], "--roughness"),
        (["sweep", "--out", "{tmp}/x", "--gd-range", "1e-5:1e-6:4"], "--gd-range"),
        (["sweep", "--out", "{tmp}/x", "--iso-classes", "A,Z"], "--iso-classes"),
        (["sweep", "--out", "{tmp}/x", "--roughness", "-1e-5"], "--roughness"),
        (["sweep", "--out", "{tmp}/x", "--roughness", "1e-5", "--dt", "1", "--duration", "0.5"], "--dt"),
    ],
)
def test_cli_bad_arguments_exit_2(argv, expected, monkeypatch, capsys, tmp_path):
    (tmp_path / "file.txt").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    rc = _main(monkeypatch, argv)
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and expected in err and "Traceback" not in err
    assert not (tmp_path / "x" / "chunks").exists()  # nothing was started
