"""Writes rtde/handshake-and-stream.bin: the recipe reply the driver expects, two data packages
and a text message, framed as the controller sends them (seed for the `rtde` fuzz target)."""
import struct
from pathlib import Path


def package(kind: bytes, payload: bytes) -> bytes:
    return struct.pack(">H", len(payload) + 3) + kind + payload


names = b"DOUBLE,VECTOR6D,VECTOR6D,VECTOR6D,INT32,INT32,UINT32,INT32,BOOL"
stream = package(b"O", bytes([1]) + names)
for t in (0.002, 0.004):
    q = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
    data = struct.pack(">d", t) + struct.pack(">6d", *q) + struct.pack(">6d", *[0.0] * 6)
    data += struct.pack(">6d", 0.4, -0.1, 0.3, 0.0, 3.14, 0.0)
    data += struct.pack(">iiIi", 7, 1, 2, 3) + bytes([0])
    stream += package(b"U", bytes([1]) + data)
text, source = b"C204A0: protective stop", b"Controller"
stream += package(b"M", bytes([len(text)]) + text + bytes([len(source)]) + source + bytes([2]))
Path(__file__).with_name("rtde").joinpath("handshake-and-stream.bin").write_bytes(stream)
