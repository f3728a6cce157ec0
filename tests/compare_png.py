#!/usr/bin/env python3
"""Compares two PNG files pixel for pixel (RGB; alpha ignored), with the
standard library only: exit status 0 when they are the same picture.

    tests/compare_png.py REFERENCE.png GOT.png
"""
# PNG decoding with the standard library only (8-bit RGB/RGBA, no interlace).
import struct, sys, zlib

def pixels(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, idat = 8, b""
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and color in (2, 6) and interlace == 0, f"{path}: unsupported PNG"
            bpp = 3 if color == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, stride, out, prev = zlib.decompress(idat), w * bpp, [], bytearray(w * bpp)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b, c = prev[i], prev[i - bpp] if i >= bpp else 0
            if f == 1: line[i] = (line[i] + a) & 255
            elif f == 2: line[i] = (line[i] + b) & 255
            elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        out.append(bytes(line[j] for j in range(stride) if bpp == 3 or j % 4 != 3))
        prev = line
    return w, h, b"".join(out)

ref, got = pixels(sys.argv[1]), pixels(sys.argv[2])
assert ref[:2] == got[:2], f"sizes differ: {ref[:2]} vs {got[:2]}"
diff = sum(1 for i in range(0, len(ref[2]), 3) if ref[2][i:i + 3] != got[2][i:i + 3])
assert diff == 0, f"{diff} pixels differ"
print(f"the final {ref[0]}x{ref[1]} frame equals rtrt-worker render")
