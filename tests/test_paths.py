"""File paths as artists have them, through the core and the add-on's PC2 cache, on every platform the tests
run on (Linux, and Windows under Wine: scripts/test_windows.sh): folders with spaces and non-ASCII names,
str and pathlib paths, and on Windows drive letters and backslashes, forward slashes and extended-length
(\\\\?\\) paths. A missing file's error names the path as the user gave it."""
import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import stokes_cage as sc
from standin import write_obj
from test_native_bind import cube

ADDON = Path(__file__).resolve().parents[1] / "addon" / "stokes_cage"


def _pc2():
    spec = importlib.util.spec_from_file_location("pc2", ADDON / "utils" / "pc2.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "Modèles 3D" / "clé à molette"
    d.mkdir(parents=True)
    v, f = cube()
    write_obj(d / "cage.obj", v, f)
    return d


def spellings(path: Path) -> list:
    """The ways a user or a script may write one path on this platform."""
    out = [path, str(path)]
    if sys.platform == "win32":
        s = str(path.resolve())
        assert s[1:3] == ":\\", s                # a drive letter and backslashes: C:\... or Z:\...
        out += [s.replace("\\", "/"), "\\\\?\\" + s, s[0].lower() + s[1:]]
    return out


def test_load_obj_takes_every_spelling_of_a_path(folder):
    v, f = cube()
    for p in spellings(folder / "cage.obj"):
        got, faces = sc.load_obj(p)
        np.testing.assert_array_equal(got, v)
        assert [list(x) for x in faces] == f


def test_a_missing_file_is_named_as_given(folder):
    for p in spellings(folder / "missing.obj"):
        with pytest.raises(sc.StokesCageError) as e:
            sc.load_obj(p)
        assert str(e.value).startswith(f"cannot read {p}: "), str(e.value)
        assert e.value.kind == "io"


def test_pc2_cache_at_a_path_with_spaces_and_accents(folder):
    pc2 = _pc2()
    frames = np.random.default_rng(0).normal(size=(3, 8, 3)).astype(np.float32)
    for k, p in enumerate(spellings(folder / "cache frames.pc2")):
        pc2.write_pc2(p, frames + k, 5.0)
        back, start = pc2.read_pc2(os.fspath(p))
        assert start == 5.0
        np.testing.assert_array_equal(back, frames + k)
