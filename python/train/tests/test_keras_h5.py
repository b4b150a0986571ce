"""The Keras HDF5 reader on the authors' speech network, and on files that are not one."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from gesture_train.keras_h5 import (
    GRU,
    Activation,
    BatchNorm,
    Dense,
    Dropout,
    KerasFormatError,
    read_keras_h5,
)

H5 = "Model_MFCC_Pros_Best.hdf5"


def test_architecture_matches_spec(src_dir: Path) -> None:
    """SPEC.md §8: (61, 30) → 2 × [TD Dense 256 → BN → ReLU → Dropout] → GRU 128 → BN → ReLU →
    Dropout → Dense 112."""
    model = read_keras_h5(src_dir / H5)
    assert model.input_shape == (61, 30)
    kinds = [type(layer) for layer in model.layers]
    block = [Dense, BatchNorm, Activation, Dropout]
    assert kinds == block + block + [GRU, BatchNorm, Activation, Dropout, Dense, Activation]
    dense = [layer for layer in model.layers if isinstance(layer, Dense)]
    assert [d.kernel.shape for d in dense] == [(30, 256), (256, 256), (128, 112)]
    assert [d.time_distributed for d in dense] == [True, True, False]
    assert all(d.activation == "linear" for d in dense)
    acts = [layer.activation for layer in model.layers if isinstance(layer, Activation)]
    assert acts == ["relu", "relu", "relu", "linear"]
    assert all(
        bn.epsilon == pytest.approx(1e-3) for bn in model.layers if isinstance(bn, BatchNorm)
    )
    (gru,) = [layer for layer in model.layers if isinstance(layer, GRU)]
    assert (gru.units, gru.activation, gru.recurrent_activation) == (128, "tanh", "hard_sigmoid")
    assert not gru.reset_after and not gru.return_sequences and not gru.go_backwards
    assert gru.kernel.shape == (256, 384) and gru.recurrent_kernel.shape == (128, 384)
    assert gru.bias.shape == (384,)
    params = sum(
        sum(
            np.size(getattr(layer, f))
            for f in (
                "kernel",
                "recurrent_kernel",
                "bias",
                "gamma",
                "beta",
                "moving_mean",
                "moving_variance",
            )
            if hasattr(layer, f)
        )
        for layer in model.layers
    )
    print(f"Keras {model.keras_version}, {len(model.layers)} layers, {params} parameters")
    # Dense 30→256, 256→256, GRU 256→128 (3 gates, one bias), Dense 128→112, 3 BNs × 4 vectors.
    expected = (30 * 256 + 256) + (256 * 256 + 256) + 3 * (256 * 128 + 128 * 128 + 128)
    expected += (128 * 112 + 112) + 4 * (256 + 256 + 128)
    assert params == expected


def test_weights_are_the_stored_arrays(src_dir: Path) -> None:
    """Every weight equals what h5py reads at its documented path, read here independently."""
    model = read_keras_h5(src_dir / H5)
    with h5py.File(src_dir / H5, "r") as f:
        config = json.loads(f.attrs["model_config"])
        assert [spec["config"]["name"] for spec in config["config"]["layers"]] == [
            layer.name for layer in model.layers
        ]
        gw = f["model_weights"]
        for layer in model.layers:
            if isinstance(layer, Dense):
                pairs = {"kernel": layer.kernel, "bias": layer.bias}
            elif isinstance(layer, BatchNorm):
                pairs = {
                    "gamma": layer.gamma,
                    "beta": layer.beta,
                    "moving_mean": layer.moving_mean,
                    "moving_variance": layer.moving_variance,
                }
            elif isinstance(layer, GRU):
                pairs = {
                    "kernel": layer.kernel,
                    "recurrent_kernel": layer.recurrent_kernel,
                    "bias": layer.bias,
                }
            else:
                continue
            for short, got in pairs.items():
                stored = gw[f"{layer.name}/{layer.name}/{short}:0"][()]
                np.testing.assert_array_equal(got, stored)
                assert np.all(np.isfinite(got))
    moving_var = [bn.moving_variance for bn in model.layers if isinstance(bn, BatchNorm)]
    assert all(np.all(v > 0) for v in moving_var)


def test_not_hdf5_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "model.hdf5"
    bad.write_text("not an HDF5 file\n")
    with pytest.raises(KerasFormatError) as err:
        read_keras_h5(bad)
    assert str(bad) in str(err.value)


def test_hdf5_without_model_config_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "weights_only.h5"
    with h5py.File(bad, "w") as f:
        f.create_dataset("x", data=np.zeros(3))
    with pytest.raises(KerasFormatError) as err:
        read_keras_h5(bad)
    assert str(bad) in str(err.value) and "model_config" in str(err.value)


def test_unsupported_layer_and_bad_shapes_are_named(src_dir: Path, tmp_path: Path) -> None:
    copy = tmp_path / H5
    shutil.copyfile(src_dir / H5, copy)
    with h5py.File(copy, "r+") as f:
        config = json.loads(f.attrs["model_config"])
        config["config"]["layers"][2]["class_name"] = "LSTM"
        f.attrs["model_config"] = json.dumps(config)
    with pytest.raises(KerasFormatError) as err:
        read_keras_h5(copy)
    assert str(copy) in str(err.value) and "LSTM" in str(err.value)

    shutil.copyfile(src_dir / H5, copy)
    with h5py.File(copy, "r+") as f:
        name = "model_weights/time_distributed_2/time_distributed_2/kernel:0"
        del f[name]
        f.create_dataset(name, data=np.zeros((200, 256), dtype=np.float32))
    with pytest.raises(KerasFormatError) as err:
        read_keras_h5(copy)
    assert "time_distributed_2" in str(err.value) and "200" in str(err.value)
