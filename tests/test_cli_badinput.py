"""Bad inputs found by a CLI sweep (session 22): each is one `didymosnet CMD: error:` line before any
work, and no input or existing output is changed."""

from __future__ import annotations

import hashlib
import shutil

import h5py
import numpy as np
import pytest

from didymosnet.cli import main
from didymosnet.data import tag_frames
from didymosnet.defaults import RANSAC_PX
from didymosnet.errors import UserError


def _cli(*argv):
    return main([str(a) for a in argv])


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _one_line(capsys, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0] and all(w in err[0] for w in words), err
    return err[0]


@pytest.fixture(scope="module")
def fm(tmp_path_factory):
    """A features file of 2 TAG frames and its matches file."""
    d = tmp_path_factory.mktemp("fm")
    f, m = d / "f.h5", d / "m.h5"
    frames = tag_frames()[:2]
    assert _cli("extract", *frames, "--features", "sift", "--n-features", "300", "--out", f, "--quiet") == 0
    assert _cli("match", f, "--exhaustive", "--out", m, "--quiet") == 0
    return f, m


def test_extract_refuses_a_matches_file_as_output(fm, tmp_path, capsys):
    m = tmp_path / "m.h5"
    shutil.copy(fm[1], m)
    before = _sha(m)
    assert _cli("extract", tag_frames()[2], "--features", "sift", "--n-features", "300", "--out", m, "--quiet") == 2
    _one_line(capsys, "not a didymosnet features file")
    assert _sha(m) == before


def test_match_refuses_a_matches_file_as_features(fm, tmp_path, capsys):
    assert _cli("match", fm[1], "--exhaustive", "--out", tmp_path / "x.h5", "--quiet") == 2
    _one_line(capsys, "is a matches file")
    assert not (tmp_path / "x.h5").exists()


def test_extract_resume_with_other_options_is_refused(fm, tmp_path, capsys):
    f = tmp_path / "f.h5"
    shutil.copy(fm[0], f)
    before = _sha(f)
    assert _cli("extract", *tag_frames()[:3], "--features", "sift", "--n-features", "100", "--out", f, "--quiet") == 2
    _one_line(capsys, "n-features 300")
    assert _sha(f) == before


def test_output_that_is_an_input_is_refused(fm, tmp_path, capsys):
    f = tmp_path / "f.h5"
    shutil.copy(fm[0], f)
    before = _sha(f)
    assert _cli("match", f, "--exhaustive", "--out", f, "--overwrite", "--quiet") == 2
    _one_line(capsys, "also an input")
    assert _cli("to-colmap", f, fm[1], "--database", f, "--overwrite") == 2
    _one_line(capsys, "also an input")
    assert _sha(f) == before
    img = tmp_path / "b.png"
    shutil.copy(tag_frames()[1], img)
    before = _sha(img)
    assert _cli("match-images", tag_frames()[0], img, "--plot", img) == 2
    _one_line(capsys, "also an input")
    seq = tmp_path / "seq"
    seq.mkdir()
    for p in tag_frames()[:3]:
        shutil.copy(p, seq)
    frame = seq / tag_frames()[0].name
    before_frame = _sha(frame)
    assert _cli("track", seq, "--features", "sift", "--out", frame, "--overwrite") == 2
    _one_line(capsys, "also an input")
    assert _sha(img) == before and _sha(frame) == before_frame


def test_output_folder_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "a.txt"
    f.write_text("keep")
    assert _cli("render", "--body", "bennu", "--n-images", "1", "--size", "32", "--out", f) == 2
    _one_line(capsys)
    assert _cli("bench", "--rows", "sift", "--ns", "10", "--repeats", "5", "--json", f / "b.json") == 2
    _one_line(capsys, "is a file")
    assert f.read_text() == "keep"


def test_bad_contact_sheet_fails_before_rendering(tmp_path, capsys):
    out = tmp_path / "scene"
    assert (
        _cli("render", "--body", "bennu", "--n-images", "1", "--size", "32", "--out", out, "--contact-sheet", tmp_path / "c.txt")
        == 2
    )
    _one_line(capsys, "--contact-sheet")
    assert not out.exists()


def test_negative_seed_is_an_argument_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        _cli("render", "--body", "bennu", "--n-images", "1", "--size", "32", "--out", tmp_path / "s", "--seed", "-1")
    assert e.value.code == 2 and "Traceback" not in capsys.readouterr().err


def test_eval_bad_outputs_and_weights_before_the_work(tmp_path, capsys):
    d = tmp_path / "adir"
    d.mkdir()
    assert _cli("eval", "patches", tmp_path / "p.h5", "--models", "sift", "--json", d) == 2
    _one_line(capsys, "is a folder")
    assert (
        _cli(
            "eval",
            "stereo",
            tmp_path,
            "--features",
            "dog+didymosnet",
            "--json",
            tmp_path / "s.json",
            "--weights-dir",
            tmp_path / "nope",
        )
        == 2
    )
    _one_line(capsys, "--weights-dir")
    with pytest.raises(SystemExit) as e:
        _cli("eval", "stereo", tmp_path, "--json", tmp_path / "s.json", "--min-overlap", "2")
    assert e.value.code == 2


def test_extract_missing_mask_is_one_line(tmp_path, capsys):
    assert (
        _cli("extract", *tag_frames()[:3], "--features", "sift", "--mask", tmp_path / "nomask.png", "--out", tmp_path / "x.h5")
        == 2
    )
    _one_line(capsys, "nomask.png")
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize(
    "train, msg",
    [
        ({"seed": -1}, "train.seed"),
        ({"seed": 1.5}, "train.seed"),
        ({"compile": "yes_please"}, "train.compile"),
        ({"channels_last": "maybe"}, "train.channels_last"),
        ({"device": ""}, "train.device"),
    ],
)
def test_config_types_checked(train, msg):
    from didymosnet.train.config import resolve_config

    with pytest.raises(UserError, match=msg):
        resolve_config({"train": train})


def test_config_model_and_head_checked():
    from didymosnet.train.config import resolve_config

    with pytest.raises(UserError, match="config model"):
        resolve_config({"model": ["a", "b"]})
    with pytest.raises(UserError, match="init.head"):
        resolve_config({"init": {"head": "banana"}})
    assert resolve_config({"train": {"bf16_binary": "auto", "compile": True}})["train"]["compile"] is True


def test_too_few_tracks_for_pairs_is_a_user_error():
    from didymosnet.metrics import sample_eval_pairs

    with pytest.raises(UserError, match="no track has two patches"):
        sample_eval_pairs(np.arange(6), 10, seed=0)


def test_unreadable_gif_and_video_are_one_line(tmp_path, capfd):
    gif, mp4 = tmp_path / "x.gif", tmp_path / "x.mp4"
    gif.write_text("hello world")
    mp4.write_text("hello world")
    assert _cli("track", gif, "--out", tmp_path / "t.h5") == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot read image frames" in err[0], err
    assert _cli("extract", mp4, "--features", "sift", "--out", tmp_path / "x.h5") == 2
    err = capfd.readouterr().err.strip().splitlines()  # FFmpeg's own log line would be a second one
    assert len(err) == 1 and "video frame" in err[0], err


def test_principal_point_without_focal_length(fm, tmp_path, capsys):
    assert _cli("to-colmap", fm[0], fm[1], "--database", tmp_path / "y.db", "--cx", "300") == 2
    _one_line(capsys, "--fx")
    assert not (tmp_path / "y.db").exists()


def test_killed_first_extract_resumes_only_with_its_options(fm, tmp_path, capsys):
    from didymosnet.outputs import partial_path

    out = tmp_path / "a.h5"
    shutil.copy(fm[0], partial_path(out))  # what a first run killed after two images leaves
    assert _cli("extract", *tag_frames()[:3], "--features", "sift", "--n-features", "100", "--out", out, "--quiet") == 2
    _one_line(capsys, "n-features 300")
    assert not out.exists()


def test_read_only_engine_cache_is_no_error(tmp_path, monkeypatch):
    """The engine's .dnet cache is best effort: an unwritable cache folder still describes."""
    from didymosnet.extractors import describer
    from didymosnet import outputs

    def refuse(path, folder=False):
        raise UserError(f"cannot write {path}: Read-only file system")

    monkeypatch.setattr(outputs, "check_writable", refuse)
    monkeypatch.setattr(describer, "_cache_file", lambda model, weights: tmp_path / "engines" / "x.dnet")
    from didymosnet.models import build_model

    describer._store(build_model("didymosnet"), "didymosnet", tmp_path / "w.pt")  # no exception
    assert not (tmp_path / "engines" / "x.dnet").exists()


def test_contact_sheet_inside_the_scene_folder_is_allowed(tmp_path):
    from didymosnet.outputs import check_not_input

    scene = tmp_path / "s"
    (scene / "images").mkdir(parents=True)
    (scene / "images" / "000000.png").write_bytes(b"x")
    (scene / "sheet.png").write_bytes(b"x")
    check_not_input((scene / "sheet.png",), (scene / "images",))  # not one of the scene's images
    with pytest.raises(UserError, match="also an input"):
        check_not_input((scene / "images" / "000000.png",), (scene / "images",))


def test_output_matched_by_an_input_glob_is_refused(tmp_path):
    from didymosnet.outputs import check_not_input

    (tmp_path / "a.png").write_bytes(b"x")
    with pytest.raises(UserError, match="also an input"):
        check_not_input((tmp_path / "a.png",), (str(tmp_path / "*.png"),))
    check_not_input((tmp_path / "b.png",), (str(tmp_path / "*.png"),))  # not there yet: not an input


def test_match_options_that_would_be_ignored_are_refused(fm, tmp_path, capsys):
    # a RANSAC threshold or intrinsics without the verification that uses them used to be dropped silently
    out = tmp_path / "m.h5"
    assert _cli("match", fm[0], "--exhaustive", "--ransac-px", "2", "--out", out, "--quiet") == 2
    _one_line(capsys, "--ransac-px", "--verify")
    for extra in (["--fx", "500"], ["--verify", "fundamental", "--fx", "500"]):
        assert _cli("match", fm[0], "--exhaustive", *extra, "--out", out, "--quiet") == 2
        _one_line(capsys, "essential")
    assert not out.exists()
    assert _cli("match", fm[0], "--exhaustive", "--verify", "fundamental", "--out", out, "--quiet") == 0
    with h5py.File(out, "r") as h:
        assert {float(g.attrs["ransac_px"]) for g in _pairs(h)} == {RANSAC_PX}  # the documented default
    assert (
        _cli(
            "match", fm[0], "--exhaustive", "--verify", "fundamental", "--ransac-px", "2", "--out", out, "--overwrite", "--quiet"
        )
        == 0
    )
    with h5py.File(out, "r") as h:
        assert {float(g.attrs["ransac_px"]) for g in _pairs(h)} == {2.0}


def _pairs(h):
    return [g for k in h for g in h[k].values() if isinstance(g, h5py.Group)]


def test_eval_weights_for_sift_only_and_models_full_without_json(tmp_path, capsys):
    # options that nothing would read: one line, not a silent success
    w = tmp_path / "w.pt"
    w.write_bytes(b"x")
    assert _cli("eval", "patches", tmp_path / "p.h5", "--models", "sift", "--weights", w, "--json", tmp_path / "o.json") == 2
    _one_line(capsys, "--weights", "sift")
    assert _cli("models", "--full") == 2
    _one_line(capsys, "--full", "--json")
    assert _cli("models", "--full", "--json") == 0


def test_a_failed_command_leaves_no_empty_output_folder(fm, tmp_path, capsys):
    # the output folders are created before the work (check_parent); a command that then fails removes
    # the ones it created and left empty, and keeps folders that were there or that hold a file
    out = tmp_path / "new" / "deeper" / "f.h5"
    assert _cli("extract", tag_frames()[0], "--mask", tmp_path / "nomask.png", "--out", out, "--quiet") == 2
    _one_line(capsys, "mask")
    assert not (tmp_path / "new").exists()
    (tmp_path / "kept").mkdir()
    assert _cli("extract", tag_frames()[0], "--mask", tmp_path / "nomask.png", "--out", tmp_path / "kept/f.h5") == 2
    assert (tmp_path / "kept").is_dir()
    good = tmp_path / "made" / "f.h5"
    assert _cli("extract", tag_frames()[0], "--features", "orb", "--n-features", "50", "--out", good, "--quiet") == 0
    assert good.is_file()


def test_extract_out_that_is_an_input_image_is_refused(tmp_path, capsys):
    # `extract a.png --out a.png --overwrite` used to replace the image with the features file;
    # also through a .txt list of images and for the --mask file
    img = tmp_path / "a.png"
    shutil.copy(tag_frames()[0], img)
    (tmp_path / "l.txt").write_text("a.png\n")
    mask = tmp_path / "m.png"
    shutil.copy(tag_frames()[1], mask)
    before = _sha(img), _sha(mask)
    for inp, out in ((img, img), (tmp_path / "l.txt", img), (img, mask)):
        extra = ["--mask", mask] if out == mask else []
        assert _cli("extract", inp, "--features", "orb", "--out", out, "--overwrite", "--quiet", *extra) == 2
        _one_line(capsys, "also an input")
    assert (_sha(img), _sha(mask)) == before


def test_make_patches_and_track_outputs_that_are_input_images_are_refused(tmp_path, capsys):
    # `make-patches --homographic a.png --out a.png --overwrite` used to replace the image with the patch
    # file; track's frames given through a .txt list were not checked
    img, other = tmp_path / "a.png", tmp_path / "b.png"
    shutil.copy(tag_frames()[0], img)
    shutil.copy(tag_frames()[1], other)
    (tmp_path / "l.txt").write_text("a.png\nb.png\n")
    before = _sha(img)
    assert _cli("make-patches", "--homographic", img, "--views", "2", "--out", img, "--overwrite", "--quiet") == 2
    _one_line(capsys, "also an input")
    assert _cli("make-patches", "--homographic", tmp_path / "l.txt", "--out", img, "--overwrite", "--quiet") == 2
    _one_line(capsys, "also an input")
    assert _cli("track", tmp_path / "l.txt", "--out", img, "--overwrite", "--quiet") == 2
    _one_line(capsys, "also an input")
    assert _sha(img) == before


def test_render_overwrite_of_the_folder_that_holds_the_mesh_is_refused(tmp_path, capsys):
    # `render --body scene/ball.obj --out scene --overwrite` used to delete the mesh with the old scene
    import trimesh  # the [test] extra installs [render]

    sc = tmp_path / "sc"
    (sc / "images").mkdir(parents=True)
    trimesh.creation.icosphere(2, radius=1.0).export(sc / "ball.obj")
    assert _cli("render", "--body", sc / "ball.obj", "--n-images", "2", "--size", "48", "--out", sc, "--overwrite") == 2
    _one_line(capsys, "holds the input")
    assert (sc / "ball.obj").is_file()


def test_an_output_that_is_the_weights_file_is_refused(tmp_path, capsys):
    # `export M --weights w.pt --out w.pt --overwrite` used to replace the weights with the deploy file
    from didymosnet.defaults import WEIGHTS_DIR

    w = tmp_path / "w.pt"
    shutil.copy(WEIGHTS_DIR / "didymosnet_pm.pt", w)
    before = _sha(w)
    assert _cli("export", "didymosnet_pm", "--weights", w, "--out", w, "--overwrite") == 2
    _one_line(capsys, "also an input")
    img = tag_frames()[0]
    assert _cli("extract", img, "--features", "fast+didymosnet_pm", "--weights", w, "--out", w, "--overwrite") == 2
    _one_line(capsys, "also an input")
    assert _cli("match-images", img, tag_frames()[1], "--weights", w, "--json", w) == 2
    _one_line(capsys, "also an input")
    assert _sha(w) == before


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory):
    sc = tmp_path_factory.mktemp("sc") / "sc"
    assert _cli("render", "--body", "bennu", "--n-images", "3", "--size", "64", "--out", sc, "--quiet") == 0
    return sc


def _tree_sha(root):
    return {p.relative_to(root): _sha(p) for p in sorted(root.rglob("*")) if p.is_file()}


def test_outputs_inside_an_input_scene_are_refused(tiny_scene, tmp_path, capsys):
    # found by a sweep (session 23): these replaced a scene's model file, image, depth or mask
    sc = tiny_scene
    before = _tree_sha(sc)
    img = sorted((sc / "images").iterdir())[0]
    mask = sorted((sc / "masks").iterdir())[0]
    depth = sorted((sc / "depth").iterdir())[0]
    cases = [
        ["make-patches", sc, "--n-features", "50", "--workers", "1", "--out", sc / "scene.json", "--overwrite"],
        ["make-patches", sc, "--n-features", "50", "--workers", "1", "--out", depth, "--overwrite"],
        ["eval", "stereo", sc, "--features", "sift", "--n-features", "50", "--max-pairs", "1", "--json", img],
        ["eval", "stereo", sc, "--features", "sift", "--n-features", "50", "--json", tmp_path / "s.json", "--table", mask],
        ["render", "--scene", sc, "--contact-sheet", mask],
    ]
    for c in cases:
        assert _cli(*c) == 2, c
        _one_line(capsys, "also an input")
    assert _tree_sha(sc) == before


def test_outputs_over_weights_files_are_refused(tmp_path, capsys):
    from didymosnet.defaults import WEIGHTS_DIR

    w = tmp_path / "w"
    w.mkdir()
    shutil.copy(WEIGHTS_DIR / "didymosnet_pm.pt", w / "didymosnet_pm.pt")
    before = _sha(w / "didymosnet_pm.pt")
    p = tmp_path / "p.h5"
    p.write_bytes(b"")
    assert _cli("eval", "patches", p, "--models", "didymosnet_pm", "--weights-dir", w, "--json", w / "didymosnet_pm.pt") == 2
    _one_line(capsys, "also an input")
    assert _sha(w / "didymosnet_pm.pt") == before
    # the package's own weights folder is never an output (its default files are what the tools read)
    new = WEIGHTS_DIR / "not_a_weights_file.h5"
    assert _cli("extract", tag_frames()[0], "--features", "orb", "--out", new, "--quiet") == 2
    _one_line(capsys, "shipped weights folder")
    assert not new.exists()


def test_train_refuses_to_write_over_what_it_reads(tmp_path, capsys):
    import yaml
    from synthpatches import make_patch_file

    from didymosnet.defaults import WEIGHTS_DIR

    pf = make_patch_file(tmp_path / "p.h5", n_tracks=60, per_track=3)
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(WEIGHTS_DIR / "didymosnet.pt", run / "model.pt")
    base = {"model": "didymosnet", "data": {"train": str(pf), "val_fraction": 0.2, "val_pairs": 50}}
    base["train"] = {"epochs": 1, "max_steps_per_epoch": 1, "batch_pairs": 16, "threads": 1}

    warm = tmp_path / "warm.yaml"
    warm.write_text(yaml.safe_dump({**base, "init": {"weights": str(run / "model.pt")}}))
    assert _cli("train", warm, "--run-dir", run, "--quiet") == 2  # the warm start would be overwritten
    _one_line(capsys, "--run-dir")
    plain = tmp_path / "plain.yaml"
    plain.write_text(yaml.safe_dump(base))
    assert _cli("train", plain, "--run-dir", run, "--quiet") == 2  # someone's model.pt, no checkpoint
    _one_line(capsys, "no checkpoint")
    own = tmp_path / "own"
    own.mkdir()
    (own / "config.yaml").write_text("# my notes\n" + yaml.safe_dump(base))
    text = (own / "config.yaml").read_text()
    assert _cli("train", own / "config.yaml", "--run-dir", own, "--quiet") == 2
    _one_line(capsys, "own record")
    assert (own / "config.yaml").read_text() == text
    assert _sha(run / "model.pt") == _sha(WEIGHTS_DIR / "didymosnet.pt")


def test_track_plot_and_out_the_same_path(tmp_path, capsys):
    t = tmp_path / "t.h5"
    assert _cli("track", *tag_frames()[:2], "--features", "orb", "--out", t, "--plot", t, "--quiet") == 2
    _one_line(capsys, "same path")
    assert not t.exists()


def test_list_pairs_and_camera_model_outputs_are_refused(fm, tiny_scene, tmp_path, capsys):
    # found by the session-23 sweep: the .txt image list, the --pairs file and the --camera model's files
    lst = tmp_path / "l.txt"
    lst.write_text("\n".join(str(p) for p in tag_frames()[:2]) + "\n")
    pairs = tmp_path / "pairs.txt"
    pairs.write_text(f"{tag_frames()[0].name} {tag_frames()[1].name}\n")
    before = _sha(lst), _sha(pairs), _tree_sha(tiny_scene)
    assert _cli("extract", lst, "--features", "orb", "--out", lst, "--overwrite", "--quiet") == 2
    _one_line(capsys, "also an input")
    assert _cli("match", fm[0], "--pairs", pairs, "--out", pairs, "--overwrite", "--quiet") == 2
    _one_line(capsys, "also an input")
    cam = ["--camera", tiny_scene]
    assert (
        _cli("match", fm[0], "--exhaustive", "--verify", "essential", *cam, "--out", tiny_scene / "cameras.bin", "--overwrite")
        == 2
    )
    _one_line(capsys, "also an input")
    assert _cli("to-colmap", fm[0], fm[1], *cam, "--database", tiny_scene / "images.bin", "--overwrite") == 2
    _one_line(capsys, "also an input")
    assert (_sha(lst), _sha(pairs), _tree_sha(tiny_scene)) == before


def test_render_into_a_folder_of_other_files_needs_overwrite(tmp_path, capsys):
    # it used to write the scene among (and over) the user's files without --overwrite
    d = tmp_path / "proj"
    (d / "images").mkdir(parents=True)
    (d / "images" / "000000.png").write_bytes(b"mine")
    assert _cli("render", "--body", "bennu", "--n-images", "2", "--size", "48", "--out", d, "--quiet") == 2
    _one_line(capsys, "not a scene")
    assert (d / "images" / "000000.png").read_bytes() == b"mine"
