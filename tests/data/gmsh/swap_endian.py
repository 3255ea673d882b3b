#!/usr/bin/env python3
"""Writes a copy of a binary Gmsh .msh file (MSH 2.2 or 4.1) in the other byte order.

usage: swap_endian.py IN.msh OUT.msh

No big-endian Gmsh was at hand, so the big-endian test files (*_be.msh) were made
from the little-endian files Gmsh 4.8.4 wrote, with this script: it walks the
binary payloads of $MeshFormat (the int 1), $Entities (4.1), $Nodes and $Elements
value by value, following the layout of the Gmsh reference manual (MSH 2.2:
int tags and counts, double coordinates; MSH 4.1: size_t counts and tags, int
entity dims/tags/types), and writes each value with its bytes reversed. ASCII
lines and other sections (here only $PhysicalNames, which is ASCII in binary
files too) are copied unchanged. Any other section is refused rather than
copied, since its payload might be binary.

As a check, the script swaps its own output back and requires the original bytes.
It is independent of the C++ reader: it was written from the format description.
"""
import struct
import sys

# Nodes per element type (Gmsh's fixed-size types 1-31, 92, 93).
NODES = {1: 2, 2: 3, 3: 4, 4: 4, 5: 8, 6: 6, 7: 5, 8: 3, 9: 6, 10: 9, 11: 10, 12: 27, 13: 18,
         14: 14, 15: 1, 16: 8, 17: 20, 18: 15, 19: 13, 20: 9, 21: 10, 22: 12, 23: 15, 24: 15,
         25: 21, 26: 4, 27: 5, 28: 6, 29: 20, 30: 35, 31: 56, 92: 64, 93: 125}
ASCII_SECTIONS = {"$PhysicalNames", "$Comments"}


class Swapper:
    def __init__(self, data):
        self.src = data
        self.pos = 0
        self.out = bytearray()
        self.order_in = "<"

    def line(self):
        """Copies one line (with its newline) unchanged and returns it without the newline."""
        end = self.src.index(b"\n", self.pos) + 1
        text = self.src[self.pos:end]
        self.out += text
        self.pos = end
        return text.decode("ascii", "replace").strip()

    def val(self, fmt):
        """Reads values `fmt` (struct codes) in the input order, writes them in the other order."""
        n = struct.calcsize("<" + fmt)
        values = struct.unpack_from(self.order_in + fmt, self.src, self.pos)
        self.out += struct.pack((">" if self.order_in == "<" else "<") + fmt, *values)
        self.pos += n
        return values if len(values) > 1 else values[0]

    def to_end(self, name):
        """Copies lines up to and including the section's $End line."""
        end = "$End" + name[1:]
        while self.line() != end:
            pass


def swap(data):
    s = Swapper(data)
    version = None
    while s.pos < len(data):
        name = s.line()
        if not name:
            continue
        if name == "$MeshFormat":
            fields = s.line().split()
            version, file_type, data_size = fields[0], int(fields[1]), int(fields[2])
            if file_type != 1 or data_size != 8 or version not in ("2.2", "4.1"):
                raise SystemExit("not a binary MSH 2.2/4.1 file with data size 8")
            s.order_in = "<" if struct.unpack_from("<i", data, s.pos)[0] == 1 else ">"
            if struct.unpack_from(s.order_in + "i", data, s.pos)[0] != 1:
                raise SystemExit("bad binary int 1 after the format line")
            s.val("i")
        elif name in ASCII_SECTIONS:
            pass
        elif name == "$Entities" and version == "4.1":
            counts = s.val("4Q")
            for dim, count in enumerate(counts):
                for _ in range(count):
                    s.val("i" + ("3d" if dim == 0 else "6d"))
                    nphys = s.val("Q")
                    if nphys:
                        s.val("%di" % nphys)
                    if dim > 0:
                        nbound = s.val("Q")
                        if nbound:
                            s.val("%di" % nbound)
        elif name == "$Nodes" and version == "2.2":
            for _ in range(int(s.line())):
                s.val("i3d")
        elif name == "$Nodes":
            blocks = s.val("4Q")[0]
            for _ in range(blocks):
                dim, _entity, parametric, n = s.val("3iQ")
                if n:
                    s.val("%dQ" % n)
                    s.val("%dd" % (n * (3 + parametric * dim)))
        elif name == "$Elements" and version == "2.2":
            m, seen = int(s.line()), 0
            while seen < m:
                etype, n, ntags = s.val("3i")
                s.val("%di" % (n * (1 + ntags + NODES[etype])))
                seen += n
        elif name == "$Elements":
            blocks = s.val("4Q")[0]
            for _ in range(blocks):
                _dim, _entity, etype, n = s.val("3iQ")
                if n:
                    s.val("%dQ" % (n * (1 + NODES[etype])))
        else:
            raise SystemExit("section %s is not handled (its payload may be binary)" % name)
        s.to_end(name)
    return bytes(s.out)


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.splitlines()[2])
    data = open(sys.argv[1], "rb").read()
    swapped = swap(data)
    if swap(swapped) != data:
        raise SystemExit("swapping twice does not give the input back")
    if swapped == data:
        raise SystemExit("nothing was swapped")
    open(sys.argv[2], "wb").write(swapped)
    print("%s -> %s (%d bytes, other byte order)" % (sys.argv[1], sys.argv[2], len(swapped)))


if __name__ == "__main__":
    main()
