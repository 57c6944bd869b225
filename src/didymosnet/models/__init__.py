"""The model zoo (HyNet, Baseline, DidymosNet, DidymosNet±, ±', scaling ablations)."""

from .descriptor import PATCH_SIZE, ConvSpec, DescriptorNet, NetSpec, check_input, pack_binary, prepare_patches, unpack_binary
from .zoo import SPECS, build_model, get_spec, interpolate_weights, list_models, load_model, load_weights, save_weights

__all__ = [
    "PATCH_SIZE",
    "ConvSpec",
    "NetSpec",
    "DescriptorNet",
    "check_input",
    "pack_binary",
    "unpack_binary",
    "prepare_patches",
    "SPECS",
    "build_model",
    "get_spec",
    "list_models",
    "load_model",
    "load_weights",
    "interpolate_weights",
    "save_weights",
]
