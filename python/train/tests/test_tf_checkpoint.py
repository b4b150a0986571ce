"""The TF tensor-bundle reader on the authors' DAE checkpoint, and on damaged copies of it."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from gesture_train.tf_checkpoint import CheckpointError, crc32c, masked_crc32c, read_checkpoint

# The DAE is [138 → 112 → 138] (SPEC.md §8); Adam keeps two slots per trainable variable, and
# layer-wise pretraining left `Var/*` tensors for the single hidden layer.
EXPECTED_SHAPES = {
    "AE_Variables/Variables/matrix1": (138, 112),
    "AE_Variables/Variables/bias1": (112,),
    "AE_Variables/Variables/matrix2": (112, 138),
    "AE_Variables/Variables/bias2": (138,),
    "AE_Variables/Var/matrix1_pretr": (138, 112),
    "AE_Variables/Var/bias1_pretr": (112,),
    "AE_Variables/Var/bias1_out": (138,),
    **{
        f"Train/AE_Variables/Variables/{v}/{slot}": shape
        for v, shape in (
            ("matrix1", (138, 112)),
            ("bias1", (112,)),
            ("matrix2", (112, 138)),
            ("bias2", (138,)),
        )
        for slot in ("Adam", "Adam_1")
    },
    "Train/beta1_power": (),
    "Train/beta2_power": (),
    "Train/global_step": (),
}


@pytest.fixture()
def checkpoint_copy(src_dir: Path, tmp_path: Path) -> Path:
    """A writable copy of the checkpoint; returns its prefix."""
    for suffix in (".index", ".data-00000-of-00001"):
        shutil.copyfile(
            src_dir / "DAE_checkpoints" / f"chkpt-final{suffix}", tmp_path / f"ck{suffix}"
        )
    return tmp_path / "ck"


def test_crc32c_check_values() -> None:
    # The standard CRC-32C check value (RFC 3720 / iSCSI) and its all-zero 32-byte vector.
    assert crc32c(b"123456789") == 0xE3069283
    assert crc32c(bytes(32)) == 0x8A9136AA
    crc = 0xE3069283
    assert masked_crc32c(b"123456789") == (((crc >> 15) | (crc << 17)) + 0xA282EAD8) % 2**32


def test_reads_every_tensor_with_its_shape(src_dir: Path) -> None:
    tensors = read_checkpoint(src_dir / "DAE_checkpoints" / "chkpt-final")
    assert {k: v.shape for k, v in tensors.items()} == EXPECTED_SHAPES
    for name, value in tensors.items():
        assert np.all(np.isfinite(value)), name
    assert tensors["Train/global_step"].dtype == np.int64
    assert int(tensors["Train/global_step"]) > 0
    print(f"{len(tensors)} tensors, global_step {int(tensors['Train/global_step'])}")


def test_autoencoder_reconstructs_its_own_poses(src_dir: Path) -> None:
    """Correctly decoded weights make encode(decode(z)) a fixed point: decoded poses lie on the
    learned manifold, so a second pass through the DAE barely moves them (a misread or transposed
    tensor would not)."""
    t = {
        k: v.astype(np.float64)
        for k, v in read_checkpoint(src_dir / "DAE_checkpoints" / "chkpt-final").items()
    }
    w1, b1 = t["AE_Variables/Variables/matrix1"], t["AE_Variables/Variables/bias1"]
    w2, b2 = t["AE_Variables/Variables/matrix2"], t["AE_Variables/Variables/bias2"]
    max_val = np.load(src_dir / "max_val.npy")
    mean_pose = np.load(src_dir / "mean_pose.npy")
    # The mean pose (0 in normalised units) must come back as itself.
    mean_err = np.abs(np.tanh(np.tanh(np.zeros(138) @ w1 + b1) @ w2 + b2) * max_val).max()
    # Poses decoded from random codes, re-encoded and decoded again.
    rng = np.random.default_rng(7)
    codes = rng.normal(scale=0.1, size=(200, 112))
    poses = np.tanh(codes @ w2 + b2)
    again = np.tanh(np.tanh(poses @ w1 + b1) @ w2 + b2)
    spread_cm = np.abs((poses - poses.mean(0)) * max_val).mean()
    err_cm = np.abs((again - poses) * max_val).mean()
    print(
        f"mean pose round trip max err {mean_err:.3f} cm; re-encode err {err_cm:.3f} cm"
        f" vs pose spread {spread_cm:.3f} cm; mean_pose head y {mean_pose[7 * 3 + 1]:.1f} cm"
    )
    assert mean_err < 1.0
    assert err_cm < 0.5 * spread_cm


def test_flipped_data_byte_fails_crc_naming_the_data_file(checkpoint_copy: Path) -> None:
    data = checkpoint_copy.with_name("ck.data-00000-of-00001")
    raw = bytearray(data.read_bytes())
    raw[130_000] ^= 0x40  # inside matrix2
    data.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(checkpoint_copy)
    assert str(data) in str(err.value) and "crc32c" in str(err.value)
    assert "matrix2" in str(err.value)


def test_truncated_data_file_is_named(checkpoint_copy: Path) -> None:
    data = checkpoint_copy.with_name("ck.data-00000-of-00001")
    data.write_bytes(data.read_bytes()[:100_000])
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(checkpoint_copy)
    assert str(data) in str(err.value) and "truncated" in str(err.value)


def test_truncated_index_is_named(checkpoint_copy: Path) -> None:
    index = checkpoint_copy.with_name("ck.index")
    index.write_bytes(index.read_bytes()[:-10])
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(checkpoint_copy)
    assert str(index) in str(err.value)


def test_corrupted_index_block_fails_its_checksum(checkpoint_copy: Path) -> None:
    index = checkpoint_copy.with_name("ck.index")
    raw = bytearray(index.read_bytes())
    raw[40] ^= 0x01  # inside the first data block (an entry's bytes)
    index.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(checkpoint_copy)
    assert str(index) in str(err.value) and "checksum" in str(err.value)


def test_missing_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError) as err:
        read_checkpoint(tmp_path / "nothing")
    assert str(tmp_path / "nothing.index") in str(err.value)
