"""The study folder (``study.json`` and the chunk files): resume without recomputing, other
arguments refused, chunk files of another study, copied over another chunk, corrupt,
incomplete or non-finite refused with a message naming the file; the progress bar."""

import io
import json
import shutil

import numpy as np
import pytest
from helpers import optimised
from study_helpers import SMALL, SPEEDS

import ehsa_jax as ej
from ehsa_jax import studies
from ehsa_jax.studies._scheduler import progress_bar
from ehsa_jax.studies._store import StudyFolder


def _run(car, out, **kw):
    with optimised():  # compiled as ``study`` (tests/studies/conftest.py), should it simulate
        return studies.cutoff_study(car, SPEEDS, out=out, **dict(dict(seeds=8, chunk_seeds=4), **SMALL, **kw))


def test_study_folder_resume_and_mismatch(table_car, study, tmp_path):
    res, out = study
    assert sorted(p.name for p in (out / "chunks").iterdir()) == ["chunk_00000.npz", "chunk_00001.npz"]
    meta = json.loads((out / "study.json").read_text())
    assert meta["args"]["tol"] == 0.01 and meta["args"]["n_seeds"] == 8
    again = _run(table_car, out)
    assert again.run["simulate_calls"] == 0 and again.run["chunks_computed"] == 0  # nothing recomputed
    for k in res.data:
        np.testing.assert_array_equal(again.data[k], res.data[k], err_msg=k)
    with pytest.raises(studies.StudyError, match="tol"):
        _run(table_car, out, tol=0.02)
    with pytest.raises(studies.StudyError, match="n_seeds"):
        _run(table_car, out, seeds=9)
    with pytest.raises(studies.StudyError, match="vehicle"):
        _run(ej.sunswift_vii("linear"), out)
    # a chunk file of another study is refused, and so are chunk files without study.json
    other = tmp_path / "other"
    (other / "chunks").mkdir(parents=True)
    (other / "chunks" / "chunk_00000.npz").write_bytes((out / "chunks" / "chunk_00000.npz").read_bytes())
    with pytest.raises(studies.StudyError, match="no study.json"):
        _run(table_car, other)
    (other / "study.json").write_text(json.dumps({"args": StudyFolder(other, {"x": 1}).args}))
    with pytest.raises(studies.StudyError):
        _run(table_car, other)
    # a corrupt (truncated) chunk file is detected, never silently used
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "study.json").write_bytes((out / "study.json").read_bytes())
    (bad / "chunks").mkdir()
    whole = (out / "chunks" / "chunk_00000.npz").read_bytes()
    (bad / "chunks" / "chunk_00000.npz").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(studies.StudyError, match="corrupt"):
        _run(table_car, bad)
    # no temporary files are left behind
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def _copy(out, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(out, dst)
    return dst


def _rewrite(path, change):
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    change(data)
    buf = io.BytesIO()
    np.savez(buf, **data)
    path.write_bytes(buf.getvalue())


def test_chunk_copied_over_another_is_refused(table_car, study, tmp_path):
    """chunk_00000.npz copied over chunk_00001.npz: its seeds are not chunk 1's (never
    duplicated seeds in the result)."""
    _, out = study
    dst = _copy(out, tmp_path)
    shutil.copyfile(dst / "chunks" / "chunk_00000.npz", dst / "chunks" / "chunk_00001.npz")
    with pytest.raises(studies.StudyError, match=r"chunk_00001\.npz.*not those of chunk 1"):
        _run(table_car, dst)


def test_chunk_with_missing_key_or_non_finite_values_is_refused(table_car, study, tmp_path):
    _, out = study
    dst = _copy(out, tmp_path)
    path = dst / "chunks" / "chunk_00001.npz"
    keep = path.read_bytes()
    _rewrite(path, lambda d: d.pop("gd_root"))
    with pytest.raises(studies.StudyError, match=r"chunk_00001\.npz: incomplete chunk file \(no gd_root\)"):
        _run(table_car, dst)
    path.write_bytes(keep)
    _rewrite(path, lambda d: d["gd_cutoff"].__setitem__((0, 1), np.nan))
    with pytest.raises(studies.StudyError, match=r"chunk_00001\.npz: gd_cutoff has 1 non-finite"):
        _run(table_car, dst)
    path.write_bytes(keep)
    _rewrite(path, lambda d: d.__setitem__("terms_lo", d["terms_lo"][..., :2]))
    with pytest.raises(studies.StudyError, match=r"chunk_00001\.npz: terms_lo has shape"):
        _run(table_car, dst)
    path.write_bytes(keep)
    assert _run(table_car, dst).run["chunks_computed"] == 0  # the intact file is used again


def test_progress_bar():
    s = io.StringIO()
    bar = progress_bar(4, 1, label="cutoff", stream=s)
    assert "1/4 chunks" in s.getvalue() and "ETA ?" in s.getvalue()
    bar.start_t -= 10.0
    bar.update(1)  # one chunk in 10 s, two to go (the resumed chunk cost nothing)
    last = s.getvalue().split("\r")[-1]
    assert "cutoff [" in last and "2/4 chunks" in last and "ETA 00:20" in last and "#" in last
    bar.update(2)
    bar.close()
    assert "4/4 chunks" in s.getvalue().split("\r")[-1]
    quiet = io.StringIO()
    bar = progress_bar(4, 0, stream=quiet, enabled=False)
    bar.update(4)
    bar.close()
    assert quiet.getvalue() == ""


def test_chunk_computed_under_other_arguments_is_refused(table_car, study, tmp_path):
    """Each chunk file holds the arguments it was computed with: a chunk of a study with another
    dt (its own hash with it) is refused naming the chunk and the setting; a chunk file without
    them (written before they were stored) is still used."""
    _, out = study
    dst = _copy(out, tmp_path)
    path = dst / "chunks" / "chunk_00001.npz"
    keep = path.read_bytes()
    args = json.loads((dst / "study.json").read_text())["args"]
    other = StudyFolder(tmp_path / "unused", dict(args, dt=0.002))

    def retag(d):
        d["args_json"] = np.frombuffer(json.dumps(other.args).encode(), np.uint8)
        d["args_hash"] = np.asarray(other.hash)

    _rewrite(path, retag)
    with pytest.raises(studies.StudyError, match=r"chunk_00001\.npz: computed under other arguments .*"
                                                 r"dt: 0\.002 in the chunk, 0\.001 in study\.json"):
        _run(table_car, dst)
    _rewrite(path, lambda d: d.__setitem__("args_json", np.frombuffer(b"[1, 2]", np.uint8)))
    with pytest.raises(studies.StudyError, match=r"chunk_00001\.npz: unreadable stored arguments"):
        _run(table_car, dst)
    path.write_bytes(keep)
    _rewrite(path, lambda d: d.pop("args_json"))  # an older chunk file: checked by its hash
    assert _run(table_car, dst).run["chunks_computed"] == 0


def test_nested_argument_differences_are_named():
    from ehsa_jax.studies._store import _differences

    old = dict(dt=0.001, search=dict(tol=0.01, close=0.9), vehicle=dict(parameters={"['k']": 1.0}))
    new = dict(dt=0.001, search=dict(tol=0.02, close=0.9), vehicle=dict(parameters={"['k']": 2.0}), extra=1)
    text = _differences(old, new)
    assert "search.tol: 0.01 in the folder, 0.02 now" in text and "vehicle.parameters.['k']: 1.0" in text
    assert "extra: absent in the folder, 1 now" in text and "dt" not in text


@pytest.mark.parametrize(
    "content, expected",
    [
        (b"[1, 2, 3]", "the document is an array"),
        (b'"args"', "the document is a string"),
        (b"null", "the document is null"),
        (b'{"study_version": 1}', "no 'args' key"),
        (b'{"args": [1, 2]}', "'args' is an array"),
        (b'{"args": {"tol": 0.01}', "not JSON"),
        (b"\xff\xfe{}", "not UTF-8"),
    ],
)
def test_study_file_of_the_wrong_shape_is_refused(table_car, tmp_path, content, expected):
    """A study.json that is not a study file gives a StudyError (an InputError) naming it."""
    (tmp_path / "chunks").mkdir()
    (tmp_path / "study.json").write_bytes(content)
    with pytest.raises(studies.StudyError, match=r"study\.json: .*" + expected.replace("(", r"\(")):
        _run(table_car, tmp_path)
    assert issubclass(studies.StudyError, ej.InputError)
