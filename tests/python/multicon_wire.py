"""Multicon's wire encoding of a value, version 1 (docs/zenoh.md), in Python.

A second implementation of host/src/net/wire.rs, written from the spec: the Zenoh tests use it
to read and write values from another language.
"""

import struct
import time

MAGIC = b"MC"
VERSION = 1
HEADER = struct.Struct("<2sBBB3xIIqd")  # 32 bytes
KINDS = ["scalar", "flag", "vector", "matrix", "transfer function"]
QUALITIES = ["good", "stale", "bad"]


def count(kind, dim0, dim1):
    """Numbers a value of this kind and dimensions holds."""
    return {
        "scalar": 1,
        "flag": 1,
        "vector": dim0,
        "matrix": dim0 * dim1,
        "transfer function": dim0 + dim1 + 1,
    }[kind]


def encode(kind, data, dims=None, quality="good", period=0.0, time_ns=None):
    """Bytes of a value. `dims` is (dim0, dim1); scalars and flags are (1, 1), vectors (n, 1)."""
    if dims is None:
        dims = (len(data), 1) if kind == "vector" else (1, 1)
    if time_ns is None:
        time_ns = time.time_ns()
    header = HEADER.pack(MAGIC, VERSION, KINDS.index(kind), QUALITIES.index(quality), dims[0], dims[1], time_ns, period)
    assert len(data) == count(kind, *dims), (kind, dims, data)
    return header + struct.pack(f"<{len(data)}d", *data)


def decode(payload):
    """A dict with kind, dims, quality, time_ns, period and data; ValueError when malformed."""
    if len(payload) < HEADER.size:
        raise ValueError(f"{len(payload)} bytes is shorter than the header")
    magic, version, kind, quality, dim0, dim1, time_ns, period = HEADER.unpack_from(payload)
    if magic != MAGIC or version != VERSION:
        raise ValueError(f"not a version {VERSION} Multicon value: {magic!r} v{version}")
    kind = KINDS[kind]
    n = count(kind, dim0, dim1)
    if len(payload) != HEADER.size + 8 * n:
        raise ValueError(f"a {kind} {dim0}x{dim1} holds {n} numbers, got {len(payload) - HEADER.size} bytes")
    data = list(struct.unpack_from(f"<{n}d", payload, HEADER.size))
    return {
        "kind": kind,
        "dims": (dim0, dim1),
        "quality": QUALITIES[quality],
        "time_ns": time_ns,
        "period": period,
        "data": data,
    }
