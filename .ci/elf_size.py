"""Flash and RAM use of an ELF image, from its section headers (no binutils
for ARM needed): flash = loadable sections stored in flash (text, rodata,
data's initial values), RAM = data + bss (+ uninit)."""
import struct
import sys


def sections(path):
    b = open(path, "rb").read()
    assert b[:4] == b"\x7fELF" and b[4] == 1, "expects a 32-bit ELF"
    shoff, = struct.unpack_from("<I", b, 0x20)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", b, 0x2E)
    hdrs = [struct.unpack_from("<IIIIIIIIII", b, shoff + i * shentsize) for i in range(shnum)]
    strtab = hdrs[shstrndx]
    for h in hdrs:
        name_off, typ, flags, addr, off, size = h[:6]
        start = strtab[4] + name_off
        name = b[start:b.index(b"\0", start)].decode()
        yield name, typ, flags, addr, size


def main(path):
    flash = ram = 0
    rows = []
    for name, typ, flags, addr, size in sections(path):
        alloc = flags & 0x2
        if not alloc or size == 0:
            continue
        nobits = typ == 8
        in_ram = 0x1000_0000 <= addr < 0x2000_0000
        if not in_ram:
            flash += size
        else:
            ram += size
            if not nobits:
                flash += size  # initial values of .data live in flash too
        rows.append((name, addr, size))
    for name, addr, size in rows:
        print(f"  {name:<16} 0x{addr:08x} {size:>8} B")
    print(f"board image: flash {flash} B ({flash / 1024:.1f} KiB), RAM {ram} B ({ram / 1024:.1f} KiB, static)")


if __name__ == "__main__":
    main(sys.argv[1])
