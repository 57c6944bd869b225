"""Stereo benchmark on a small rendered scene (bennu, 4 images, 256 px, rendered once per module)."""

import json
import shutil

import h5py
import numpy as np
import pytest

from didymosnet.errors import UserError
from didymosnet.eval import stereo as es
from didymosnet.scenes.render import RenderConf, render_scene


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "bennu4"
    render_scene("bennu", out, 4, seed=0, conf=RenderConf(size=256), workers=2, progress=False)
    return out


@pytest.fixture(scope="module")
def sift_run(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval_out")
    res = es.evaluate_stereo([scene], ["sift", "superpoint"], (500,), out_dir=out, figures=True)
    return out, res


def _chance_precision(scene, out, n_pairs):
    """Precision of random one-to-one matches between the same keypoints (the chance level)."""
    sd = es.SceneData(scene)
    pairs = es.sample_pairs(sd, es.StereoConf())[:n_pairs]
    rng = np.random.default_rng(0)
    vals = []
    from didymosnet.patches.correspond import image_keypoints, correspond_pair

    with h5py.File(out / "cache" / sd.cache_key / "sift-n500.h5", "r") as f:
        for a, b, _, _ in pairs:
            kpa, _ = es.read_cached_features(f, sd.name(a))
            kpb, _ = es.read_cached_features(f, sd.name(b))
            gt = correspond_pair(
                image_keypoints(kpa, sd.view(a)), image_keypoints(kpb, sd.view(b)), sd.view(a), sd.view(b), scale_tol=np.inf
            )
            k = min(len(kpa), len(kpb))
            m = np.stack([rng.permutation(len(kpa))[:k], rng.permutation(len(kpb))[:k]], 1)
            vals.append(es.match_metrics(m, gt.ia, gt.ib, len(kpa))["precision"])
    return 100 * float(np.mean(vals))


def test_sift_precision_clearly_above_chance(scene, sift_run):
    out, res = sift_run
    (r,) = [x for x in res["results"] if x["feature"] == "sift"]
    assert r["available"] and r["n_pairs"] >= 2
    chance = _chance_precision(scene, out, r["n_pairs"])
    assert r["precision"] > max(1.0, 10 * chance), (r, chance)
    assert 0 < r["recall"] <= 100 and 0 < r["accuracy"] <= 100
    assert 0 < r["matches"] <= 500
    for k in ("auc5", "auc10", "auc20"):
        assert 0 <= r[k] <= 100
    assert r["auc5"] <= r["auc10"] <= r["auc20"]


def test_superpoint_without_weights_is_unavailable(sift_run):
    _, res = sift_run
    (r,) = [x for x in res["results"] if x["feature"] == "superpoint"]
    assert r["available"] is False and r["precision"] is None and r["auc5"] is None
    md = es.format_table(res)
    assert "| superpoint | n/a" in md and "| sift |" in md


def test_plot_written(sift_run):
    from didymosnet.tools.plots import plot_stereo

    out, res = sift_run
    (shown,) = res["figures"]  # one scene, float features only (superpoint is n/a)
    assert not shown.binary and [r.feature for r in shown.rows] == ["sift"]
    r = shown.rows[0]
    assert len(r.correct) == len(r.matches) and 0 < r.correct.sum() <= r.gt
    png = plot_stereo(out / "plots" / "stereo.png", shown)
    assert png.stat().st_size > 10_000


def test_cli_writes_figures_and_json(scene, tmp_path):
    from didymosnet.cli import main

    out = tmp_path / "s.json"
    assert (
        main(
            [
                "eval",
                "stereo",
                str(scene),
                "--features",
                "sift",
                "--n-features",
                "200",
                "--max-pairs",
                "2",
                "--json",
                str(out),
                "--plots",
                str(tmp_path / "figs"),
            ]
        )
        == 0
    )
    assert "figures" not in json.loads(out.read_text())
    (png,) = (tmp_path / "figs").glob("stereo_*_float.png")
    assert png.stat().st_size > 10_000


def test_feature_cache_reused_and_invalidated(scene, tmp_path):
    from didymosnet.extractors import get_extractor

    sd = es.SceneData(scene)
    ids = sd.ids[:2]
    p = es.export_features(sd, ids, get_extractor("sift", n_features=100), 100, tmp_path)
    with h5py.File(p, "r") as f:
        h0, n0 = f.attrs["config_hash"], len(f[sd.name(ids[0])]["keypoints"])
    assert n0 <= 100
    with h5py.File(p, "a") as f:  # mark the file: reused as long as the config is unchanged
        f[sd.name(ids[0])].attrs["marker"] = 1
    es.export_features(sd, ids, get_extractor("sift", n_features=100), 100, tmp_path)
    with h5py.File(p, "r") as f:
        assert f[sd.name(ids[0])].attrs.get("marker") == 1
    es.export_features(sd, ids, get_extractor("sift", n_features=100, contrast_threshold=0.02), 100, tmp_path)
    with h5py.File(p, "r") as f:
        assert f.attrs["config_hash"] != h0 and "marker" not in f[sd.name(ids[0])].attrs


def test_same_named_scenes_do_not_share_cached_features(scene, tmp_path):
    # the cache used to be keyed by the folder name alone: a second scene "x" in another folder read the
    # first one's features. Now each scene has its own cache folder, so the features are its own
    import cv2

    from didymosnet.extractors import get_extractor

    a, b = tmp_path / "one" / "x", tmp_path / "two" / "x"
    shutil.copytree(scene, a)
    shutil.copytree(scene, b)
    sa, sb = es.SceneData(a), es.SceneData(b)
    i = sb.ids[0]
    img = sb.scene.image_path(i)
    cv2.imwrite(str(img), np.ascontiguousarray(cv2.imread(str(img), cv2.IMREAD_GRAYSCALE)[::-1]))  # b's image differs
    assert sa.key == sb.key and sa.cache_key != sb.cache_key
    ext = get_extractor("sift", n_features=100)
    pa = es.export_features(sa, [i], ext, 100, tmp_path / "c")
    pb = es.export_features(sb, [i], ext, 100, tmp_path / "c")
    assert pa != pb
    with h5py.File(pa, "r") as fa, h5py.File(pb, "r") as fb:
        ka, kb = fa[sa.name(i)]["keypoints"][()], fb[sb.name(i)]["keypoints"][()]
    assert ka.shape != kb.shape or not np.allclose(ka, kb)
    assert es.SceneData(a).cache_key == sa.cache_key  # stable: the same scene finds its cache again


def test_scene_without_depth_points_to_render_depth_only(scene, tmp_path):
    bare = tmp_path / "nodepth"
    shutil.copytree(scene, bare)
    shutil.rmtree(bare / "depth")
    with pytest.raises(UserError, match="--depth-only"):
        es.evaluate_stereo([bare], ["sift"], (100,), out_dir=tmp_path / "o")


def test_cli_writes_json_and_table(scene, tmp_path):
    from didymosnet.cli import main

    out = tmp_path / "r" / "stereo.json"
    rc = main(
        ["eval", "stereo", str(scene), "--features", "orb", "--n-features", "200,300", "--max-pairs", "2", "--json", str(out)]
    )
    assert rc == 0
    res = json.loads(out.read_text())
    assert [(r["feature"], r["n_features"]) for r in res["results"]] == [("orb", 200), ("orb", 300)]
    assert res["config"]["max_pairs"] == 2 and res["results"][0]["n_pairs"] <= 2
    assert {"scene", "matches", "precision", "recall", "accuracy", "auc5", "auc10", "auc20"} <= set(res["results"][0])
    md = out.with_suffix(".md").read_text()
    assert "Binary descriptors" in md and "| orb |" in md


def test_nan_depth_pairs_are_counted_not_dropped_silently(scene, tmp_path):
    """A range map that is all NaN (rays that miss): its pairs are left out, and the log says how many and why."""
    import shutil
    from pathlib import Path

    d = tmp_path / "scene"
    shutil.copytree(scene, d)
    first = sorted((d / "depth").glob("*.npy"))[0]
    np.save(first, np.full_like(np.load(first), np.nan))
    (d / "masks" / f"{first.stem}.png").unlink(missing_ok=True)
    sd = es.SceneData(d)
    stats = {}
    pairs = es.sample_pairs(sd, es.StereoConf(), stats)
    assert stats["no_depth"] >= 1 and stats["low_overlap"] >= stats["no_depth"]
    assert all(first.stem not in (Path(sd.name(a)).stem, Path(sd.name(b)).stem) for a, b, *_ in pairs)
    msgs = []
    es.evaluate_stereo([d], ["orb"], n_features=(100,), out_dir=tmp_path / "out", log=msgs.append)
    assert any("no finite depth" in m for m in msgs), msgs


def test_damaged_cache_rebuilt_and_missing_superpoint_file_is_na(scene, tmp_path):
    from didymosnet.extractors import get_extractor

    sd = es.SceneData(scene)
    ext = get_extractor("sift", n_features=50)
    p = es.export_features(sd, sd.ids[:1], ext, 50, tmp_path)
    p.write_bytes(p.read_bytes()[:200])  # a crash mid-write: not an HDF5 file any more
    logs = []
    p2 = es.export_features(sd, sd.ids[:1], ext, 50, tmp_path, log=logs.append)
    assert p2 == p and any("unreadable" in m for m in logs)
    kp, d = es.read_cached_features(h5py.File(p, "r"), sd.name(sd.ids[0]))
    assert 0 < len(kp) <= 50 and d.shape == (len(kp), 128)
    res = es.evaluate_stereo(
        [scene],
        ["superpoint"],
        (50,),
        out_dir=tmp_path / "o",
        superpoint_weights=tmp_path / "nope.pth",
        conf=es.StereoConf(max_pairs=1),
    )
    (r,) = res["results"]
    assert r["available"] is False and "not found" in r["reason"]
