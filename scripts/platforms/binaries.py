"""What a native module is made of, read from its bytes: the imports and exports of a Windows DLL (PE32+),
and the architecture, minimum macOS, libraries, symbols and code signature of a Mach-O bundle.

Pure Python on purpose: tests/platforms/test_wheels.py checks the cross-built wheels with it wherever they
were built, and it is a second reader beside the linkers' own tools (llvm-objdump, mingw's objdump), not
their output parsed back. Only what the checks need is read; anything else in the file is skipped.

    pe(data)    -> PE(machine, exports, imports={dll: [names]})
    macho(data) -> MachO(cpu, filetype, minos, dylibs, exported, undefined, signature)
    verify_code_signature(data, m) -> (pages, page size), every page's SHA-256 matched (raises if one does not)
"""
import hashlib
import struct
from dataclasses import dataclass, field

# -- Windows: PE32+ -------------------------------------------------------------------------------------

PE_AMD64, PE_ARM64 = 0x8664, 0xAA64


@dataclass
class PE:
    machine: int
    exports: list
    imports: dict = field(default_factory=dict)      # DLL name (as written) -> imported names


def pe(data: bytes) -> PE:
    if data[:2] != b"MZ":
        raise ValueError("not a PE file (no MZ header)")
    off = struct.unpack_from("<I", data, 0x3C)[0]
    if data[off:off + 4] != b"PE\0\0":
        raise ValueError("not a PE file (no PE signature)")
    machine, nsections, _, _, _, opt_size, _ = struct.unpack_from("<HHIIIHH", data, off + 4)
    opt = off + 24
    if struct.unpack_from("<H", data, opt)[0] != 0x20B:
        raise ValueError("not PE32+ (a 64-bit image)")
    ndirs = struct.unpack_from("<I", data, opt + 108)[0]
    dirs = [struct.unpack_from("<II", data, opt + 112 + 8 * i) for i in range(ndirs)]
    sections = []
    for i in range(nsections):
        s = opt + opt_size + 40 * i
        vsize, va, rawsize, raw = struct.unpack_from("<IIII", data, s + 8)
        sections.append((va, max(vsize, rawsize), raw))

    def at(rva):
        for va, size, raw in sections:
            if va <= rva < va + size:
                return raw + rva - va
        raise ValueError(f"RVA {rva:#x} is in no section")

    def cstr(rva):
        o = at(rva)
        return data[o:data.index(b"\0", o)].decode()

    exports = []
    if ndirs > 0 and dirs[0][0]:
        e = at(dirs[0][0])
        nnames, names = struct.unpack_from("<I", data, e + 24)[0], struct.unpack_from("<I", data, e + 32)[0]
        exports = [cstr(struct.unpack_from("<I", data, at(names) + 4 * i)[0]) for i in range(nnames)]
    imports = {}

    def thunks(rva, into):
        o = at(rva)
        while (t := struct.unpack_from("<Q", data, o)[0]) != 0:
            into.append(f"#{t & 0xFFFF}" if t >> 63 else cstr((t & 0x7FFFFFFF) + 2))   # +2: the hint
            o += 8

    if ndirs > 1 and dirs[1][0]:
        d = at(dirs[1][0])
        while True:
            lookup, _, _, name, iat = struct.unpack_from("<IIIII", data, d)
            if name == 0:
                break
            thunks(lookup or iat, imports.setdefault(cstr(name), []))
            d += 20
    if ndirs > 13 and dirs[13][0]:                     # delay-loaded DLLs count as dependencies too
        d = at(dirs[13][0])
        while True:
            _, name, _, _, names = struct.unpack_from("<IIIIII", data, d)[:5]
            if name == 0:
                break
            thunks(names, imports.setdefault(cstr(name), []))
            d += 32
    return PE(machine, exports, imports)


# -- macOS: Mach-O 64-bit -------------------------------------------------------------------------------

CPU_X86_64, CPU_ARM64 = 0x01000007, 0x0100000C
MH_DYLIB, MH_BUNDLE = 6, 8
LC_SYMTAB, LC_LOAD_DYLIB, LC_VERSION_MIN_MACOSX, LC_CODE_SIGNATURE, LC_BUILD_VERSION = 0x2, 0xC, 0x24, 0x1D, 0x32
LC_LOAD_WEAK_DYLIB, LC_REEXPORT_DYLIB, LC_LAZY_LOAD_DYLIB, LC_LOAD_UPWARD_DYLIB = 0x80000018, 0x8000001F, 0x20, 0x80000023
DYLIB_COMMANDS = {LC_LOAD_DYLIB, LC_LOAD_WEAK_DYLIB, LC_REEXPORT_DYLIB, LC_LAZY_LOAD_DYLIB, LC_LOAD_UPWARD_DYLIB}
PLATFORM_MACOS = 1


@dataclass
class MachO:
    cpu: int
    filetype: int
    minos: tuple                # (major, minor, patch) the loader requires, from LC_BUILD_VERSION or LC_VERSION_MIN
    dylibs: list                # install names of every library it loads
    exported: set               # defined external symbols (with Mach-O's leading underscore)
    undefined: set              # external symbols looked up at load time
    signature: tuple = None     # (offset, size) of LC_CODE_SIGNATURE's blob, if any


def _version(v):
    return (v >> 16, (v >> 8) & 0xFF, v & 0xFF)


def macho(data: bytes) -> MachO:
    magic, cpu, _, filetype, ncmds, _, _, _ = struct.unpack_from("<IiiIIIII", data, 0)
    if magic != 0xFEEDFACF:
        raise ValueError(f"not a 64-bit little-endian Mach-O (magic {magic:#x}; a fat file is not expected)")
    o, minos, dylibs, symtab, signature = 32, None, [], None, None
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, o)
        if cmd == LC_BUILD_VERSION:
            platform, mv = struct.unpack_from("<II", data, o + 8)
            if platform != PLATFORM_MACOS:
                raise ValueError(f"built for Apple platform {platform}, not macOS")
            minos = _version(mv)
        elif cmd == LC_VERSION_MIN_MACOSX:
            minos = _version(struct.unpack_from("<I", data, o + 8)[0])
        elif cmd in DYLIB_COMMANDS:
            name = struct.unpack_from("<I", data, o + 8)[0]
            dylibs.append(data[o + name:data.index(b"\0", o + name)].decode())
        elif cmd == LC_SYMTAB:
            symtab = struct.unpack_from("<IIII", data, o + 8)
        elif cmd == LC_CODE_SIGNATURE:
            signature = struct.unpack_from("<II", data, o + 8)
        o += size
    exported, undefined = set(), set()
    if symtab:
        symoff, nsyms, stroff, _ = symtab
        for i in range(nsyms):
            strx, ntype, _, _, _ = struct.unpack_from("<IBBHQ", data, symoff + 16 * i)
            if ntype & 0xE0 or not ntype & 0x01:       # debugging entries, or not external
                continue
            name = data[stroff + strx:data.index(b"\0", stroff + strx)].decode()
            (undefined if ntype & 0x0E == 0 else exported).add(name)
    return MachO(cpu, filetype, minos, dylibs, exported, undefined, signature)


CSMAGIC_EMBEDDED_SIGNATURE, CSMAGIC_CODEDIRECTORY = 0xFADE0CC0, 0xFADE0C02
CS_HASHTYPE_SHA256 = 2


def verify_code_signature(data: bytes, m: MachO) -> tuple:
    """Check the code directory of an (ad-hoc or linker) signature the way the kernel does when it maps a
    page: every page's SHA-256 up to codeLimit equals the hash stored for it. Returns (pages, page size)."""
    if m.signature is None:
        raise ValueError("no LC_CODE_SIGNATURE: arm64 macOS refuses to load unsigned code")
    off, size = m.signature
    blob = data[off:off + size]
    magic, _, count = struct.unpack_from(">III", blob, 0)
    if magic != CSMAGIC_EMBEDDED_SIGNATURE:
        raise ValueError(f"signature blob magic {magic:#x}, not an embedded signature")
    for i in range(count):
        _, at = struct.unpack_from(">II", blob, 12 + 8 * i)
        if struct.unpack_from(">I", blob, at)[0] != CSMAGIC_CODEDIRECTORY:
            continue
        (_, _, version, _, hash_off, _, nspecial, ncode, limit, hash_size, hash_type, _, page_log2) = \
            struct.unpack_from(">IIIIIIIIIBBBB", blob, at)
        if hash_type != CS_HASHTYPE_SHA256 or hash_size != 32:
            raise ValueError(f"code directory hash type {hash_type} (size {hash_size}), not SHA-256")
        if limit > off:
            raise ValueError(f"code limit {limit} runs past the signature at {off}")
        page = 1 << page_log2
        if ncode != -(-limit // page):
            raise ValueError(f"{ncode} page hashes for a code limit of {limit} bytes in {page}-byte pages")
        for p in range(ncode):
            want = blob[at + hash_off + 32 * p:at + hash_off + 32 * (p + 1)]
            got = hashlib.sha256(data[p * page:min((p + 1) * page, limit)]).digest()
            if got != want:
                raise ValueError(f"page {p} of {ncode} does not match its signed hash: the file changed after signing")
        return ncode, page
    raise ValueError("the signature has no code directory")
