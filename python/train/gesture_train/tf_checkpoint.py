"""Reader of TensorFlow's tensor-bundle checkpoints (`NAME.index` + `NAME.data-00000-of-00001`).

The authors' motion autoencoder ships as a TF1 checkpoint; this module reads it with NumPy alone,
so importing the model needs no TensorFlow. The `.index` file is a LevelDB-style SSTable mapping
tensor names to `BundleEntryProto` messages (dtype, shape, shard, offset, size, masked crc32c); the
`.data` shards hold the raw little-endian tensor bytes at those offsets.

    tensors = read_checkpoint(Path("DAE_checkpoints/chkpt-final"))
    tensors["AE_Variables/Variables/matrix2"].shape  # (112, 138)
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# LevelDB table footer: two block handles padded to 40 bytes, then this 8-byte magic number.
_TABLE_MAGIC = 0xDB4775248B80FB57
_FOOTER_LEN = 48
# Each block is followed by a 1-byte compression type and a 4-byte masked crc32c.
_BLOCK_TRAILER_LEN = 5
_CRC_MASK_DELTA = 0xA282EAD8

# TensorFlow DataType enum values (types.proto) this reader decodes, with their NumPy dtype.
_DTYPES: dict[int, np.dtype] = {
    1: np.dtype("<f4"),  # DT_FLOAT
    2: np.dtype("<f8"),  # DT_DOUBLE
    3: np.dtype("<i4"),  # DT_INT32
    4: np.dtype("u1"),  # DT_UINT8
    5: np.dtype("<i2"),  # DT_INT16
    6: np.dtype("i1"),  # DT_INT8
    9: np.dtype("<i8"),  # DT_INT64
    10: np.dtype("?"),  # DT_BOOL
    17: np.dtype("<u2"),  # DT_UINT16
    19: np.dtype("<f2"),  # DT_HALF
    22: np.dtype("<u4"),  # DT_UINT32
    23: np.dtype("<u8"),  # DT_UINT64
}


class CheckpointError(ValueError):
    """A checkpoint file is missing, truncated, corrupted or uses an unsupported feature."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


@dataclass(frozen=True)
class TensorEntry:
    """One tensor's record in the index: where its bytes are and what they mean."""

    name: str
    dtype: int  # TensorFlow DataType enum value
    shape: tuple[int, ...]
    shard_id: int
    offset: int  # byte offset in the data shard
    size: int  # number of bytes
    crc32c: int | None  # masked crc32c of the bytes, when the writer stored one

    @property
    def numpy_dtype(self) -> np.dtype | None:
        """The NumPy dtype of this tensor, or None when this reader does not decode it."""
        return _DTYPES.get(self.dtype)


def _make_crc32c_table() -> list[int]:
    """Byte-wise lookup table of the reflected Castagnoli polynomial 0x82F63B78."""
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x82F63B78 if crc & 1 else crc >> 1
        table.append(crc)
    return table


_CRC32C_TABLE = _make_crc32c_table()


def crc32c(data: bytes) -> int:
    """The CRC-32C (Castagnoli) checksum of `data`, as LevelDB and TensorFlow compute it."""
    crc = 0xFFFFFFFF
    table = _CRC32C_TABLE
    for byte in data:
        crc = table[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def masked_crc32c(data: bytes) -> int:
    """LevelDB's masked CRC (rotate right by 15, add a constant) stored next to checksummed data."""
    crc = crc32c(data)
    return ((((crc >> 15) | (crc << 17)) & 0xFFFFFFFF) + _CRC_MASK_DELTA) & 0xFFFFFFFF


def _varint(buf: bytes, pos: int, path: Path) -> tuple[int, int]:
    """Decodes a base-128 varint at `pos`; returns (value, next position)."""
    value = 0
    shift = 0
    while True:
        if pos >= len(buf):
            raise CheckpointError(path, "truncated varint")
        byte = buf[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, pos
        shift += 7
        if shift > 63:
            raise CheckpointError(path, "varint longer than 10 bytes")


def _proto_fields(buf: bytes, path: Path) -> list[tuple[int, int, int | bytes]]:
    """Splits a protobuf message into (field number, wire type, value) triples.

    Varints come back as int, fixed32/fixed64 as int, length-delimited fields as bytes.
    """
    fields: list[tuple[int, int, int | bytes]] = []
    pos = 0
    while pos < len(buf):
        key, pos = _varint(buf, pos, path)
        number, wire = key >> 3, key & 7
        value: int | bytes
        if wire == 0:
            value, pos = _varint(buf, pos, path)
        elif wire == 1:
            if pos + 8 > len(buf):
                raise CheckpointError(path, "truncated fixed64 field")
            (value,) = struct.unpack_from("<Q", buf, pos)
            pos += 8
        elif wire == 2:
            length, pos = _varint(buf, pos, path)
            if pos + length > len(buf):
                raise CheckpointError(path, "truncated length-delimited field")
            value = bytes(buf[pos : pos + length])
            pos += length
        elif wire == 5:
            if pos + 4 > len(buf):
                raise CheckpointError(path, "truncated fixed32 field")
            (value,) = struct.unpack_from("<I", buf, pos)
            pos += 4
        else:
            raise CheckpointError(path, f"unsupported protobuf wire type {wire}")
        fields.append((number, wire, value))
    return fields


def _parse_shape(buf: bytes, path: Path) -> tuple[int, ...]:
    """Decodes a TensorShapeProto: repeated Dim (field 2, each with size in field 1)."""
    dims: list[int] = []
    for number, _, value in _proto_fields(buf, path):
        if number == 2 and isinstance(value, bytes):
            size = 0
            for dim_number, _, dim_value in _proto_fields(value, path):
                if dim_number == 1 and isinstance(dim_value, int):
                    # int64 is encoded two's complement in a 64-bit varint
                    size = dim_value - (1 << 64) if dim_value >= 1 << 63 else dim_value
            if size < 0:
                raise CheckpointError(path, f"unknown or negative dimension {size}")
            dims.append(size)
        elif number == 3 and value:
            raise CheckpointError(path, "tensor of unknown rank")
    return tuple(dims)


def _parse_entry(name: str, buf: bytes, path: Path) -> TensorEntry:
    """Decodes a BundleEntryProto (fields 1 dtype … 6 crc32c; 7 slices is unsupported)."""
    dtype = 0
    shape: tuple[int, ...] = ()
    shard_id = offset = size = 0
    crc: int | None = None
    for number, wire, value in _proto_fields(buf, path):
        if number == 1 and isinstance(value, int):
            dtype = value
        elif number == 2 and isinstance(value, bytes):
            shape = _parse_shape(value, path)
        elif number == 3 and isinstance(value, int):
            shard_id = value
        elif number == 4 and isinstance(value, int):
            offset = value
        elif number == 5 and isinstance(value, int):
            size = value
        elif number == 6 and wire == 5 and isinstance(value, int):
            crc = value
        elif number == 7:
            raise CheckpointError(path, f"tensor {name!r} is stored as slices (unsupported)")
    return TensorEntry(name, dtype, shape, shard_id, offset, size, crc)


def _read_block(table: bytes, offset: int, size: int, path: Path) -> bytes:
    """Returns the contents of the SSTable block at (offset, size) after checking its trailer."""
    end = offset + size
    if offset < 0 or end + _BLOCK_TRAILER_LEN > len(table):
        raise CheckpointError(path, f"block at {offset}+{size} runs past the end of the file")
    contents = table[offset:end]
    kind = table[end]
    (stored,) = struct.unpack_from("<I", table, end + 1)
    if masked_crc32c(contents + bytes([kind])) != stored:
        raise CheckpointError(path, f"checksum mismatch in the block at byte {offset}")
    if kind != 0:
        raise CheckpointError(path, f"compressed block (type {kind}) is not supported")
    return contents


def _block_entries(block: bytes, path: Path) -> list[tuple[bytes, bytes]]:
    """Decodes the prefix-compressed key/value entries of one block (restart array ignored)."""
    if len(block) < 4:
        raise CheckpointError(path, "block shorter than its restart count")
    (num_restarts,) = struct.unpack_from("<I", block, len(block) - 4)
    data_end = len(block) - 4 - 4 * num_restarts
    if data_end < 0:
        raise CheckpointError(path, f"block claims {num_restarts} restart points")
    entries: list[tuple[bytes, bytes]] = []
    key = b""
    pos = 0
    while pos < data_end:
        shared, pos = _varint(block, pos, path)
        unshared, pos = _varint(block, pos, path)
        value_len, pos = _varint(block, pos, path)
        if shared > len(key) or pos + unshared + value_len > data_end:
            raise CheckpointError(path, "corrupted block entry")
        key = key[:shared] + block[pos : pos + unshared]
        pos += unshared
        entries.append((key, block[pos : pos + value_len]))
        pos += value_len
    return entries


def _block_handle(buf: bytes, pos: int, path: Path) -> tuple[int, int, int]:
    """Decodes a BlockHandle (offset, size varints); returns (offset, size, next position)."""
    offset, pos = _varint(buf, pos, path)
    size, pos = _varint(buf, pos, path)
    return offset, size, pos


def read_index(index_path: Path) -> dict[str, TensorEntry]:
    """Reads a tensor-bundle `.index` file: every tensor's entry by name (the header is checked).

    Raises CheckpointError naming the file when it is missing, truncated or corrupted.
    """
    try:
        table = index_path.read_bytes()
    except OSError as err:
        raise CheckpointError(index_path, f"cannot read: {err.strerror or err}") from err
    if len(table) < _FOOTER_LEN:
        raise CheckpointError(index_path, f"{len(table)} bytes is too short for an SSTable")
    footer = table[-_FOOTER_LEN:]
    (magic,) = struct.unpack_from("<Q", footer, _FOOTER_LEN - 8)
    if magic != _TABLE_MAGIC:
        raise CheckpointError(index_path, "no SSTable magic number at the end (truncated?)")
    _, _, pos = _block_handle(footer, 0, index_path)  # metaindex: unused by tensor bundles
    index_offset, index_size, _ = _block_handle(footer, pos, index_path)

    entries: dict[str, TensorEntry] = {}
    header_seen = False
    index_block = _read_block(table, index_offset, index_size, index_path)
    for _, handle in _block_entries(index_block, index_path):
        offset, size, _ = _block_handle(handle, 0, index_path)
        for key, value in _block_entries(_read_block(table, offset, size, index_path), index_path):
            if key == b"":
                _check_header(value, index_path)
                header_seen = True
                continue
            name = key.decode("utf-8", errors="replace")
            entries[name] = _parse_entry(name, value, index_path)
    if not header_seen:
        raise CheckpointError(index_path, "no bundle header entry (not a tensor bundle?)")
    return entries


def _check_header(buf: bytes, path: Path) -> None:
    """Checks BundleHeaderProto: one shard, little-endian (field 2 = 0)."""
    num_shards = 1
    for number, _, value in _proto_fields(buf, path):
        if number == 1 and isinstance(value, int):
            num_shards = value
        elif number == 2 and value != 0:
            raise CheckpointError(path, "big-endian tensor bundle is not supported")
    if num_shards != 1:
        raise CheckpointError(path, f"{num_shards} data shards; only 1 is supported")


def read_checkpoint(prefix: Path, verify_crc: bool = True) -> dict[str, np.ndarray]:
    """Reads every tensor of the checkpoint `prefix` (`prefix.index`, `prefix.data-00000-of-00001`).

    Tensors come back in their stored dtype and shape. With `verify_crc`, each tensor's bytes are
    checked against the masked crc32c in its entry. Raises CheckpointError naming the bad file.
    """
    index_path = prefix.with_name(prefix.name + ".index")
    data_path = prefix.with_name(prefix.name + ".data-00000-of-00001")
    entries = read_index(index_path)
    try:
        data = data_path.read_bytes()
    except OSError as err:
        raise CheckpointError(data_path, f"cannot read: {err.strerror or err}") from err
    tensors: dict[str, np.ndarray] = {}
    for name, entry in entries.items():
        dtype = entry.numpy_dtype
        if dtype is None:
            raise CheckpointError(
                index_path, f"tensor {name!r} has unsupported dtype {entry.dtype}"
            )
        count = int(np.prod(entry.shape, dtype=np.int64))
        if entry.size != count * dtype.itemsize:
            raise CheckpointError(
                index_path,
                f"tensor {name!r}: {entry.size} bytes do not fit shape {entry.shape} of {dtype}",
            )
        end = entry.offset + entry.size
        if end > len(data):
            raise CheckpointError(
                data_path,
                f"tensor {name!r} needs bytes {entry.offset}..{end} but the file has {len(data)}"
                " (truncated?)",
            )
        raw = data[entry.offset : end]
        if verify_crc and entry.crc32c is not None and masked_crc32c(raw) != entry.crc32c:
            raise CheckpointError(data_path, f"tensor {name!r}: crc32c mismatch (corrupted data)")
        tensors[name] = np.frombuffer(raw, dtype=dtype).reshape(entry.shape).copy()
    return tensors
