#!/usr/bin/env python3
"""Writes the fuzz targets' seed corpora (tests/fuzz/corpus/TARGET/seed-*) from
the real test volumes in tests/data, brick files made by `lodcast prep`, zstd
frames made by the `zstd` tool and the Lua tables the samples use. Each seed is
a small, valid input: a real header cut down to a few voxels of its own data.
Inputs found by fuzzing (crash-*) are kept beside them and not touched here.

Usage: python3 tests/fuzz/make_seeds.py [BUILD/lodcast]  (from the repository root)
"""
import gzip
import os
import struct
import subprocess
import sys
import tempfile
import zlib

LODCAST = sys.argv[1] if len(sys.argv) > 1 else "build/lodcast"
DATA = "tests/data"
CORPUS = "tests/fuzz/corpus"


def seed(target, name, data):
    os.makedirs(f"{CORPUS}/{target}", exist_ok=True)
    with open(f"{CORPUS}/{target}/seed-{name}", "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def real_bytes(path, n, at=None):
    """n bytes from the middle of a real data file (gzip ones decompressed)."""
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rb") as f:
        d = f.read()
    at = len(d) // 2 if at is None else at
    return d[at:at + n]


def header_lines(path, drop=(), set_=()):
    """A real NRRD header's lines, minus `drop` fields, with `set_` fields replaced or added."""
    lines = [l for l in open(path).read().splitlines() if l.split(":")[0] not in drop]
    for key, value in set_:
        lines = [l for l in lines if not l.startswith(key + ":")] + [f"{key}: {value}"]
    return "\n".join(lines) + "\n\n"


def nrrd():
    tooth = f"{DATA}/tooth-103x94x161-u16be"
    seed("nrrd", "tooth-u16be-detached", header_lines(f"{tooth}/tooth.nhdr", drop=("content",),
         set_=(("sizes", "4 4 4"), ("data file", "f.raw"))).encode() + real_bytes(f"{tooth}/tooth.raw", 128))
    an = f"{DATA}/aneurism-256-u8"
    seed("nrrd", "aneurism-u8-gzip-detached", header_lines(f"{an}/aneurism.nhdr",
         set_=(("sizes", "4 4 4"), ("data file", "f.raw"))).encode()
         + gzip.compress(real_bytes(f"{an}/aneurism.raw.gz", 64, at=128 * 256 * 256 + 128 * 256 + 100), mtime=0))
    hy = f"{DATA}/hydrogen-64-f32"
    seed("nrrd", "hydrogen-f32-gzip-attached", header_lines(f"{hy}/hydrogen.nhdr", drop=("data file",),
         set_=(("sizes", "4 4 4"),)).encode() + gzip.compress(real_bytes(f"{hy}/hydrogen.raw.gz", 256), mtime=0))
    head = f"{DATA}/ct-head-64x64x93-i16"
    seed("nrrd", "quarter-i16-pattern", open(f"{head}/quarter.nhdr").read())
    seed("nrrd", "quarter-i16-pattern-one-file", header_lines(f"{head}/quarter.nhdr",
         set_=(("sizes", "4 4 2"), ("data file", "f.%d 1 1 1 3"))).encode() + real_bytes(f"{head}/quarter.40", 64))
    # The two inputs issue 10 reported (a crash and an abort in teem before lodcast guarded them).
    seed("nrrd", "issue10-datafile-format-string", header_lines(f"{head}/quarter.nhdr",
         set_=(("data file", "x%d%s%s%s.raw 1 2 1"),)))
    seed("nrrd", "issue10-long-line", header_lines(f"{an}/aneurism.nhdr", set_=(("content", "x" * 1100),)))
    seed("nrrd", "quarter-i16-attached-directions", header_lines(f"{head}/quarter.nhdr", drop=("data file", "spacings"),
         set_=(("sizes", "4 4 2"), ("space directions", "(3.2,0,0) (0,3.2,0) (0,0,1.5)"),
               ("space origin", "(-100,-100,0)"))).encode() + real_bytes(f"{head}/quarter.40", 64))


def metaimage():
    mha = open(f"{DATA}/ct-chest-256x256x133-u8/LIDC2.mha", "rb").read()
    end = mha.index(b"\n", mha.index(b"ElementDataFile")) + 1
    lines = mha[:end].decode().splitlines()
    voxels = zlib.decompressobj().decompress(mha[end:], 256 * 256 * 70)[256 * 256 * 66 + 256 * 128 + 120:][:64]

    def header(data_file, compressed=None):
        out = []
        for l in lines:
            key = l.split(" = ")[0]
            if key == "DimSize": l = "DimSize = 4 4 4"
            if key == "ElementDataFile": l = f"ElementDataFile = {data_file}"
            if key == "CompressedData" and compressed is None: l = "CompressedData = False"
            if key == "CompressedDataSize":
                if compressed is None: continue
                l = f"CompressedDataSize = {len(compressed)}"
            out.append(l)
        return ("\n".join(out) + "\n").encode()

    seed("metaimage", "lidc2-u8-local", header("LOCAL") + voxels)
    packed = zlib.compress(voxels, 9)
    seed("metaimage", "lidc2-u8-local-zlib", header("LOCAL", packed) + packed)
    seed("metaimage", "lidc2-u8-detached", header("f.raw") + voxels)


def nifti():
    for name, path in (("ct-abdomen-i32-scl", "ct-abdomen-122x101x112-i32/example_ct.nii.gz"),
                       ("bonsai-u8", "bonsai-256-u8/bonsai.nii.gz")):
        with gzip.open(f"{DATA}/{path}", "rb") as f:
            d = f.read()
        vox_offset = int(struct.unpack_from("<f", d, 108)[0])
        bitpix = struct.unpack_from("<h", d, 72)[0]
        h = bytearray(d[:vox_offset])
        struct.pack_into("<4h", h, 40, 3, 4, 4, 4)
        seed("nifti", name, bytes(h) + d[len(d) // 2:][:4 * 4 * 4 * bitpix // 8])


def raw():
    tooth = real_bytes(f"{DATA}/tooth-103x94x161-u16be/tooth.raw", 128)
    seed("raw", "tooth-u16-big", b"--dims 4,4,4 --type u16 --endian big\n" + tooth)
    seed("raw", "tooth-i16-offset-range", b"--dims 3,4,5 --type i16 --offset 8 --spacing 1,1,2.5 --range 0,1000\n"
         + tooth)
    hy = real_bytes(f"{DATA}/hydrogen-64-f32/hydrogen.raw.gz", 256)
    seed("raw", "hydrogen-f32-percentiles", b"--dims 4,4,4 --type f32 --range p1,p99 --block 8 --bins 16\n" + hy)


def lcv_and_frames():
    with tempfile.TemporaryDirectory() as tmp:
        out = f"{tmp}/n.lcv"
        subprocess.run([LODCAST, "prep", "gen:noise:16,16,16:3", "-o", out, "--block", "8", "--quiet"],
                       check=True, stdout=subprocess.DEVNULL)
        # corpus/lcv/*-version1 is the same file as a version 1 writer made it (the
        # 256-byte header before orientation); prep writes version 2 only, so it is kept, not made.
        seed("lcv", "prep-noise-16-block-8", open(out, "rb").read())
        raw_path = f"{tmp}/t.raw"
        with open(raw_path, "wb") as f:
            f.write(real_bytes(f"{DATA}/tooth-103x94x161-u16be/tooth.raw", 10 * 10 * 10 * 2))
        subprocess.run([LODCAST, "prep", raw_path, "--dims", "10,10,10", "--type", "u16", "--endian", "big",
                        "-o", out, "--block", "8", "--bins", "8", "--quiet"], check=True, stdout=subprocess.DEVNULL)
        seed("lcv", "prep-tooth-u16-10-edge-blocks", open(out, "rb").read())
        # The zstd target's file is one block of 16^3 u16: levels of 8192, 1024, 128, 16 and 2 bytes.
        voxels = real_bytes(f"{DATA}/tooth-103x94x161-u16be/tooth.raw", 8192)
        for n in (8192, 1024, 128, 2):
            with open(f"{tmp}/v", "wb") as f:  # from a file, so the frame says its size as prep's do
                f.write(voxels[:n])
            frame = subprocess.run(["zstd", "-q", "-c", "--check", "-3", f"{tmp}/v"], check=True,
                                   stdout=subprocess.PIPE).stdout
            seed("zstd_frame", f"tooth-{n}-bytes", frame)


def lua():
    seed("lua_tf", "ramp", "{{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}}")
    seed("lua_tf", "tf-batch-heart", "{\n  {0.00, 0, 0, 0, 0}, {0.40, 0.8, 0.1, 0.1, 0}, {0.46, 0.9, 0.15, 0.12, 0.25},\n"
         "  {0.54, 0.95, 0.25, 0.2, 0.25}, {0.58, 1.0, 1.0, 1.0, 0.0}, {0.70, 1.0, 1.0, 1.0, 0.04},\n"
         "  {1.00, 1.0, 1.0, 1.0, 0.12},\n}")
    seed("lua_tf", "raw-units", "{raw = true, {0, 0, 0, 0, 0}, {300, 1, 0.5, 0.3, 0}, {1200, 1, 1, 1, 0.8}}")
    seed("lua_tf", "metatable-index", "setmetatable({}, {__index = function(t, k) if type(k) == 'number' then return {k / 2, 1, 1, 1, k / 2} end end,"
         " __len = function() return 2 end})")
    seed("lua_camera", "perspective", "{eye = {0, -500, 0}, target = {0, 0, 0}, up = {0, 0, 1}, fov = 30}")
    seed("lua_camera", "ortho", "{eye = {128, -1e6, 66}, target = {128, 128, 66}, up = {0, 0, 1}, ortho_height = 40}")
    seed("tf_file", "raw-units", "return {raw = true, {0, 0, 0, 0, 0}, {300, 1, 0.5, 0.3, 0}, {1200, 1, 1, 1, 0.8}}\n")
    seed("tf_file", "computed", "local pts = {}\nfor i = 0, 10 do\n  local v = i / 10\n"
         "  pts[#pts + 1] = {v, math.sqrt(v), v * v, 1 - v, string.len('ab') * v / 4}\nend\n"
         "table.insert(pts, 1, {0, 0, 0, 0, 0})\nreturn pts\n")


nrrd()
metaimage()
nifti()
raw()
lcv_and_frames()
lua()
