"""Flash and RAM use of an ELF image, from its section headers (no binutils
for ARM needed): flash = loadable sections stored in flash (text, rodata,
data's initial values), RAM = data + bss (+ uninit)."""
import struct
import sys


def sections(b):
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


def symbols(b):
    """(name, size) of every function and object in the symbol table."""
    secs = list(sections(b))
    shoff, = struct.unpack_from("<I", b, 0x20)
    shentsize, = struct.unpack_from("<H", b, 0x2E)
    for i, (name, typ, *_rest) in enumerate(secs):
        if typ != 2:  # SHT_SYMTAB
            continue
        h = struct.unpack_from("<IIIIIIIIII", b, shoff + i * shentsize)
        off, size, link, entsize = h[4], h[5], h[6], h[9]
        strh = struct.unpack_from("<IIIIIIIIII", b, shoff + link * shentsize)
        for k in range(size // entsize):
            st_name, _value, st_size, st_info = struct.unpack_from("<IIIB", b, off + k * entsize)
            if st_size and st_info & 0xF in (1, 2):  # object, function
                start = strh[4] + st_name
                yield b[start:b.index(b"\0", start)].decode(errors="replace"), st_size


def per_filter(b):
    """Flash of each filter's own code (its module's functions), and of the
    code they share (the fusion module's helpers, the maths, libm)."""
    groups = {"madgwick": 0, "complementary": 0, "ekf": 0, "gonio": 0, "shared": 0}
    for name, size in symbols(b):
        # Legacy Rust mangling: a path is length-prefixed segments
        # (_ZN14gonio_firmware6fusion3ekf…), impl paths read `fusion..ekf..`.
        for g in ("madgwick", "complementary", "ekf", "gonio"):
            if f"6fusion{len(g)}{g}" in name or f"fusion..{g}.." in name:
                groups[g] += size
                break
        else:
            if any(k in name for k in ("14gonio_firmware6fusion", "14gonio_firmware4math", "gonio_firmware..fusion",
                                        "gonio_firmware..math", "4libm")):
                groups["shared"] += size
    return groups


def main(path):
    b = open(path, "rb").read()
    flash = ram = 0
    rows = []
    for name, typ, flags, addr, size in sections(b):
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
    groups = per_filter(b)
    shared = groups.pop("shared")
    print("flash per filter (its own functions; all four share " f"{shared} B of fusion helpers, maths and libm):")
    for g, size in groups.items():
        print(f"  {g:<14} {size:>6} B")


if __name__ == "__main__":
    main(sys.argv[1])
