"""`--cluster` (didymosnet.cluster, Dask): the same bytes as a serial run, and a worker killed mid-run
changes nothing. Skipped only where dask.distributed is not installed (it is in the [test] extra)."""

from __future__ import annotations

import json
import os
import signal

import h5py
import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from didymosnet import cluster as dcluster  # noqa: E402
from didymosnet.errors import UserError  # noqa: E402
from didymosnet.patches import make_patches  # noqa: E402
from didymosnet.scenes.render import RenderConf, render_scene  # noqa: E402


@pytest.fixture(scope="module")
def client():
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50)
    c = distributed.Client(cl)
    yield c
    c.close()
    cl.close()


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("scene") / "bennu"
    render_scene("bennu", out, 12, seed=4, conf=RenderConf(size=160), workers=1, progress=False)
    return out


def _files(root):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _h5_equal(a, b):
    with h5py.File(a) as fa, h5py.File(b) as fb:
        names = []
        fa.visit(names.append)
        for n in names:
            if isinstance(fa[n], h5py.Dataset):
                assert np.array_equal(fa[n][()], fb[n][()]), n
        return fa["patches"].shape[0]


def test_parse_cluster():
    assert dcluster.parse_cluster("local:3") == ("local", 3)
    assert dcluster.parse_cluster("tcp://10.0.0.1:8786") == ("address", "tcp://10.0.0.1:8786")
    for bad in ("local:0", "local:x", "host:8786", ""):
        with pytest.raises(UserError):
            dcluster.parse_cluster(bad)


def test_render_on_cluster_is_byte_identical(tmp_path, client):
    conf = RenderConf(size=96)
    render_scene("bennu", tmp_path / "serial", 4, seed=7, conf=conf, workers=1, progress=False)
    render_scene("bennu", tmp_path / "dask", 4, seed=7, conf=conf, progress=False, cluster=client)
    a, b = _files(tmp_path / "serial"), _files(tmp_path / "dask")
    assert a.keys() == b.keys() and len(a) >= 4 * 3 + 4  # images, depth, masks + COLMAP + scene.json
    assert all(a[k] == b[k] for k in a), [str(k) for k in a if a[k] != b[k]]


def test_make_patches_on_cluster_equals_serial(tmp_path, scene, client):
    make_patches([scene], tmp_path / "serial.h5", workers=1, progress=False, log=lambda *a: None)
    make_patches([scene], tmp_path / "dask.h5", progress=False, log=lambda *a: None, cluster=client)
    assert _h5_equal(tmp_path / "serial.h5", tmp_path / "dask.h5") > 60


def test_make_patches_survives_a_killed_worker(tmp_path, scene, monkeypatch):
    """SIGKILL one worker while pair tasks run: Dask reruns its tasks, the file is the serial one."""
    from didymosnet.patches import build

    make_patches([scene], tmp_path / "serial.h5", workers=1, progress=False, log=lambda *a: None)
    monkeypatch.setattr(build, "PAIR_CHUNK", 2)  # many small pair tasks, so one is running when we kill
    killed = []
    orig = dcluster.run_tasks

    def run_tasks_and_kill(client, fn, args_list, desc, progress=True, unit="task"):
        pids = client.run(os.getpid)
        for k, r in orig(client, fn, args_list, desc, progress, unit):
            if fn.__name__ == "_c_pairs" and not killed:
                busy = [w for w, t in client.processing().items() if t] or list(pids)
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed.append(busy[0])
            yield k, r

    monkeypatch.setattr(dcluster, "run_tasks", run_tasks_and_kill)
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50)
    with distributed.Client(cl) as c:
        make_patches([scene], tmp_path / "dask.h5", progress=False, log=lambda *a: None, cluster=c)
    cl.close()
    assert killed
    assert _h5_equal(tmp_path / "serial.h5", tmp_path / "dask.h5") > 60


def test_eval_stereo_on_cluster_same_records(tmp_path, scene, client):
    from didymosnet.eval.stereo import StereoConf, evaluate_stereo

    conf = StereoConf(max_pairs=None)
    a = evaluate_stereo([scene], ["sift", "orb"], (200,), out_dir=tmp_path / "serial", conf=conf)
    b = evaluate_stereo([scene], ["sift", "orb"], (200,), out_dir=tmp_path / "dask", conf=conf, cluster=client)
    assert a["results"] and json.dumps(a["results"], sort_keys=True) == json.dumps(b["results"], sort_keys=True)
    assert a["results"][0]["n_pairs"] > 0


def _interrupted_render(out, n, after, conf, monkeypatch):
    """Render ``n`` Bennu images (seed 9) into ``out``, interrupted after ``after`` of them; returns the
    list the render tasks append to (cleared) and the original task function."""
    from didymosnet.scenes import render as R

    calls, orig = [], R._render_task

    def dies(*task):
        if len(calls) == after:
            raise KeyboardInterrupt
        calls.append(task[1])
        return orig(*task)

    monkeypatch.setattr(R, "_render_task", dies)
    with pytest.raises(KeyboardInterrupt):
        render_scene("bennu", out, n, seed=9, conf=conf, workers=1, progress=False)
    calls.clear()
    return calls, orig


def test_render_resume_skips_finished_images_and_matches(tmp_path, monkeypatch):
    """An interrupted render (killed after 3 of 6 images) resumes with --resume: it renders only
    the other 3, and the folder equals an uninterrupted render byte for byte."""
    from didymosnet.scenes import render as R

    conf = RenderConf(size=64)
    render_scene("bennu", tmp_path / "full", 6, seed=9, conf=conf, workers=1, progress=False)
    calls, orig = _interrupted_render(tmp_path / "cut", 6, 3, conf, monkeypatch)
    assert not (tmp_path / "cut" / "cameras.bin").exists()
    monkeypatch.setattr(R, "_render_task", lambda *t: (calls.append(t[1]), orig(*t))[1])
    with pytest.raises(UserError, match="other options"):
        render_scene("bennu", tmp_path / "cut", 6, seed=10, conf=conf, workers=1, progress=False, resume=True)
    calls.clear()  # the refused call left the interrupted run's records as they were
    render_scene("bennu", tmp_path / "cut", 6, seed=9, conf=conf, workers=1, progress=False, resume=True)
    assert sorted(calls) == ["000003.png", "000004.png", "000005.png"]
    a, b = _files(tmp_path / "full"), _files(tmp_path / "cut")
    assert a.keys() == b.keys() and all(a[k] == b[k] for k in a)


def test_render_resume_of_a_render_by_an_older_version(tmp_path, monkeypatch):
    """A render interrupted under a version without some of today's options (its run record lacks them)
    resumes when today's values are those options' defaults, and is refused when one is not."""
    import json

    from didymosnet.scenes import render as R

    conf = RenderConf(size=64)
    calls, orig = _interrupted_render(tmp_path / "cut", 4, 2, conf, monkeypatch)
    rec = tmp_path / "cut" / R.WORK / "run.json"
    sig = json.loads(rec.read_text())
    for k in ("stray_light", "deblur"):  # options added in session 21
        del sig["meta"]["renderer"][k]
    rec.write_text(json.dumps(sig))
    calls.clear()
    monkeypatch.setattr(R, "_render_task", lambda *t: (calls.append(t[1]), orig(*t))[1])
    with pytest.raises(UserError, match="other options"):  # today's value is not the default the old run had
        render_scene(
            "bennu", tmp_path / "cut", 4, seed=9, conf=RenderConf(size=64, deblur=0.01), workers=1, progress=False, resume=True
        )
    render_scene("bennu", tmp_path / "cut", 4, seed=9, conf=conf, workers=1, progress=False, resume=True)
    assert sorted(calls) == ["000002.png", "000003.png"]
    assert (tmp_path / "cut" / "cameras.bin").exists() or (tmp_path / "cut" / "cameras.txt").exists()


def test_same_run_signature_rules():
    from didymosnet.scenes.render import _option_defaults, _same_run

    d = {"renderer": {"deblur": 0.0}, "campaign": {"camera": None, "cone_deg": 0.0}}
    r = lambda **kw: {"meta": {"renderer": kw}}  # noqa: E731
    assert _same_run(r(a=1), r(a=1, deblur=0.0), d)  # an option added since, at its default
    assert not _same_run(r(a=1), r(a=1, deblur=0.1), d)  # ... at another value
    assert not _same_run(r(a=1), r(a=1, grain=0.0), d)  # an unknown option
    assert not _same_run(r(a=1, gone=2), r(a=1), d)  # an option removed since
    assert not _same_run({"a": 1}, {"a": 1, "deblur": 0.0}, d)  # defaults apply only where their class is
    ph = lambda **kw: r(campaign=[{"w": 1, **kw}])  # noqa: E731
    assert _same_run(ph(), ph(camera=None), d)  # inside the list of phases
    assert not _same_run(ph(), ph(cone_deg=35.0), d)  # a Phase's default, not RenderConf's cone_deg
    assert not _same_run(r(p=[1, 2]), r(p=[1]), d)
    real = _option_defaults()
    assert real["renderer"]["cone_deg"] == 35.0 and real["campaign"]["cone_deg"] == 0.0
