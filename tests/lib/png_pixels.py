"""The pixels of an 8-bit RGB or RGBA PNG as ivr writes it (non-interlaced),
undone filter by filter with the standard library only, for the test
scripts that measure images (the MPI tests run on whatever python3 is
first on PATH, which may lack numpy and PIL)."""
import struct
import zlib


def rgb_rows(path):
    """(width, height, rows): rows[y][x] is the (r, g, b) of pixel (x, y)."""
    data = open(path, "rb").read()
    pos, idat = 8, b""
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and colour in (2, 6), path
            bpp = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, prev, stride, rows = zlib.decompress(idat), bytearray(w * bpp), w * bpp, []
    for y in range(h):
        f = raw[y * (stride + 1)]
        row = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = row[x - bpp] if x >= bpp else 0
            b, c = prev[x], prev[x - bpp] if x >= bpp else 0
            p = a + b - c
            pred = [0, a, b, (a + b) // 2,
                    a if abs(p - a) <= abs(p - b) and abs(p - a) <= abs(p - c)
                    else b if abs(p - b) <= abs(p - c) else c][f]
            row[x] = (row[x] + pred) & 255
        rows.append([tuple(row[x * bpp:x * bpp + 3]) for x in range(w)])
        prev = row
    return w, h, rows
