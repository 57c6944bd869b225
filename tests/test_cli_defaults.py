"""Every command's defaults are the library's (issue #17: the CLI derives or matches them, never drifts)."""

import dataclasses

from didymosnet.cli import build_parser


def _args(*argv):
    return build_parser().parse_args(list(argv))


def test_feature_count_default_is_one_number_everywhere():
    from didymosnet.defaults import N_FEATURES
    from didymosnet.extractors import get_extractor
    from didymosnet.patches.build import default_conf as patch_conf
    from didymosnet.tools.extract import extract_features
    from didymosnet.tools.matching import match_image_pair

    import inspect

    assert get_extractor("sift").conf["n_features"] == N_FEATURES
    assert inspect.signature(extract_features).parameters["n_features"].default == N_FEATURES
    assert inspect.signature(match_image_pair).parameters["n_features"].default == N_FEATURES
    assert patch_conf["n_features"] == N_FEATURES
    assert _args("extract", "x.png", "--out", "f.h5").n_features == N_FEATURES
    assert _args("match-images", "a.png", "b.png").n_features == N_FEATURES
    assert _args("track", "seq", "--out", "t.h5").n_features == N_FEATURES
    assert _args("make-patches", "scene", "--out", "p.h5").n_features == N_FEATURES


def test_stereo_defaults_are_stereoconf():
    from didymosnet.eval.conf import StereoConf

    a = _args("eval", "stereo", "scene", "--json", "o.json")
    d = StereoConf()
    assert (a.max_pairs, a.max_perspective, a.min_overlap, a.ransac_iters, a.seed) == (
        d.max_pairs,
        d.max_perspective,
        d.min_overlap,
        d.ransac_iters,
        d.seed,
    )


def test_render_patches_match_and_demo_defaults():
    import inspect

    from didymosnet.demo import run_demo
    from didymosnet.features.geometry import RANSAC_PX
    from didymosnet.patches import homographic
    from didymosnet.patches.build import default_conf
    from didymosnet.scenes.render import RenderConf
    from didymosnet.tools.extract import extract_features

    r, c = _args("render", "--body", "bennu", "--out", "s"), RenderConf()
    assert (r.size, r.fov, r.bits, r.points_per_image) == (c.size, c.fov_deg, c.bits, c.points_per_image)
    assert r.preset == c.preset == "legacy"  # the renderer of the standard datasets stays the default
    assert {f.name for f in dataclasses.fields(RenderConf)} >= {"size", "fov_deg", "bits", "points_per_image"}
    m = _args("make-patches", "scene", "--out", "p.h5")
    assert (m.detector, m.contrast_threshold, m.max_perspective, m.max_px, m.angle_tol) == (
        default_conf["detector"],
        default_conf["contrast_threshold"],
        default_conf["max_perspective"],
        default_conf["max_px"],
        default_conf["angle_tol"],
    )
    assert m.views == homographic.default_conf["views"]
    assert _args("match", "f.h5", "--out", "m.h5", "--exhaustive").ransac_px is None  # RANSAC_PX with --verify
    assert _args("match-images", "a.png", "b.png").ransac_px == RANSAC_PX
    assert _args("track", "seq", "--out", "t.h5").ransac_px == RANSAC_PX
    assert (
        _args("extract", "x.png", "--out", "f.h5").max_side == inspect.signature(extract_features).parameters["max_side"].default
    )
    assert _args("demo").n_features == inspect.signature(run_demo).parameters["n_features"].default


def test_extract_help_names_every_feature_and_detector():
    """`extract --help` lists the features by hand (building the parser imports no numpy): every preset
    and every DETECTOR+MODEL detector must be in it."""
    import argparse
    import re

    from didymosnet.extractors import PRESETS
    from didymosnet.extractors.patchnet import DETECTORS

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices["extract"]
    text = next(a.help for a in sub._actions if "--features" in a.option_strings)
    names = set(re.findall(r"[a-z0-9_]+(?:\+[A-Za-z0-9_]+)?", text))
    assert set(PRESETS) <= names, set(PRESETS) - names
    assert {f"{d}+MODEL" for d in DETECTORS} <= names, {f"{d}+MODEL" for d in DETECTORS} - names
