"""The readers of a run folder (load_log, viip plot, viip metrics, check_scene_xml): only
known members, each bounded by the log's tick count; config and metrics checked by type;
every failure one line, exit 2 -- each repro of the probe, and a fuzz of mutated folders."""

import io
import json
import shutil
import tempfile
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from viip.cli import main
from viip.errors import LogFormatError
from viip.log import load_log
from viip.readers import check_scene_xml


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A short stand run folder to mutate."""
    out = tmp_path_factory.mktemp("readers") / "r"
    assert main(["stand", "--duration", "0.05", "--quiet", "--out", str(out)]) == 0
    return out


def _copy(run, tmp_path) -> Path:
    d = tmp_path / "copy"
    shutil.copytree(run, d)
    return d


def _edit_config(d, **change):
    c = json.loads((d / "config.json").read_text())
    c.update(change)
    (d / "config.json").write_text(json.dumps(c))


def _edit_log(d, **change):
    with np.load(d / "log.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(change)
    np.savez_compressed(d / "log.npz", **{k: v for k, v in arrays.items() if v is not None})


def _bad(capsys, argv, *must):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and len(err.splitlines()) == 1, (rc, err)
    for m in must:
        assert m in err, (m, err)
    return err


@pytest.mark.parametrize("command", ["plot", "metrics"])
@pytest.mark.parametrize("case,edit,must", [
    ("deep", lambda d: (d / "config.json").write_text('{"a": ' + "[" * 50_000 + "]" * 50_000 + "}"), "nested deeper"),
    ("null", lambda d: _edit_config(d, height=None), "'height' is null"),
    ("motion", lambda d: _edit_config(d, motion=["stand"]), "'motion'"),
    ("robot", lambda d: _edit_config(d, robot=["hoap1"]), "'robot'"),
    ("bool", lambda d: _edit_config(d, push=True), "'push' is true"),
    ("constant_t", lambda d: _edit_log(d, t=np.zeros(50)), "'t' must be finite and increasing"),
    ("nan_t", lambda d: _edit_log(d, t=np.full(50, np.nan)), "'t' must be finite"),
    ("status", lambda d: (d / "metrics.json").write_text('{"status": "great"}'), "'status'"),
    ("huge_json", lambda d: (d / "config.json").write_text(" " * (5 << 20) + "{}"), "larger than"),
    ("not_utf8", lambda d: (d / "config.json").write_bytes(b'{"a": "\xff"}'), "invalid JSON"),
    ("big_size", lambda d: _edit_log(d, residual=np.zeros((50, 100)), residual_names=np.array(["x"] * 100)),
     "size B is at most 64"),
    ("object_dtype", lambda d: zipfile.ZipFile(d / "log.npz", "a").writestr("q.npy", _npy_object()), "q"),
])
@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_a_bad_run_folder_is_one_line(capsys, run, tmp_path, command, case, edit, must):
    d = _copy(run, tmp_path)
    edit(d)
    _bad(capsys, [command, str(d)], "run_dir", must)


def _npy_object() -> bytes:
    f = io.BytesIO()
    header = {"descr": "|O", "fortran_order": False, "shape": (50, 32)}
    np.lib.format.write_array_header_1_0(f, header)
    return f.getvalue() + b"\x00" * 64


def test_an_unknown_member_is_not_read(run, tmp_path):
    """A 150 M-element member of a 2.8 MB log cost 1.24 GB in every reader: now it is skipped."""
    d = _copy(run, tmp_path)
    with zipfile.ZipFile(d / "log.npz", "a", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        with zf.open("junk.npy", "w", force_zip64=True) as f:  # 150 M bytes (uint8: quick to deflate)
            np.lib.format.write_array_header_1_0(f, {"descr": "|u1", "fortran_order": False, "shape": (150_000_000,)})
            block = bytes(1 << 20)
            for _ in range(143):
                f.write(block)
            f.write(bytes(150_000_000 - 143 * (1 << 20)))
    assert (d / "log.npz").stat().st_size < 5e6
    tracemalloc.start()
    log = load_log(d)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "junk" not in log and peak < 20e6, peak


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_a_known_member_larger_than_its_tick_count_allows_is_not_read(run, tmp_path):
    d = _copy(run, tmp_path)
    with zipfile.ZipFile(d / "log.npz", "a") as zf:  # a second 'q' header: (50, 10**7) floats, 4 GB
        with zf.open("q.npy", "w", force_zip64=True) as f:
            np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": (50, 10**7)})
    with pytest.raises(LogFormatError, match="nq is at most"):
        load_log(d)


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_too_many_ticks_are_refused_from_the_header(run, tmp_path):
    d = _copy(run, tmp_path)
    with zipfile.ZipFile(d / "log.npz", "a") as zf:
        with zf.open("t.npy", "w", force_zip64=True) as f:
            np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": (10**9,)})
    with pytest.raises(LogFormatError, match="ticks"):
        load_log(d)


def test_plot_writes_no_file_through_a_symlink(capsys, run, tmp_path):
    d = _copy(run, tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (d / "loci.png").unlink()
    (d / "loci.png").symlink_to(victim)
    assert main(["plot", str(d)]) == 0, capsys.readouterr().err
    assert victim.read_text() == "precious"
    assert not (d / "loci.png").is_symlink() and (d / "loci.png").read_bytes()[:4] == b"\x89PNG"
    assert not [p for p in d.iterdir() if ".tmp" in p.name]


# -- scene.xml -----------------------------------------------------------------------------------


def _scene(d: Path, body: str, name="scene.xml") -> Path:
    p = d / name
    p.write_text(f"<mujoco>{body}</mujoco>")
    return p


def test_a_scene_inside_its_folder_passes(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "foot.stl").write_text("solid")
    _scene(tmp_path, "<worldbody/>", "part.xml")
    check_scene_xml(_scene(tmp_path, '<compiler meshdir="meshes"/><include file="part.xml"/>'
                                     '<asset><mesh file="foot.stl"/></asset>'))


@pytest.mark.parametrize("body,must", [
    ('<include file="/etc/hostname"/>', "outside"),
    ('<include file="../x.xml"/>', "outside"),
    ('<compiler meshdir="/usr/share"/>', "outside"),
    ('<compiler meshdir=".."/><asset><mesh file="a.stl"/></asset>', "outside"),
    ('<asset><mesh file="sub/../../a.stl"/></asset>', "outside"),
    ('<asset><texture file="C:\\\\x.png"/></asset>', "outside"),
    ('<asset><hfield file="link.png"/></asset>', "resolves to"),
    ('<include file="inner.xml"/>', "outside"),
    ('<worldbody', "not valid XML"),
])
def test_a_scene_reaching_outside_its_folder_is_refused(tmp_path, body, must):
    (tmp_path / "link.png").symlink_to("/etc/hostname")
    _scene(tmp_path, '<include file="../../escape.xml"/>', "inner.xml")
    with pytest.raises(LogFormatError, match=must):
        check_scene_xml(_scene(tmp_path, body))


def test_a_scene_with_entities_is_refused(tmp_path):
    p = tmp_path / "scene.xml"
    p.write_text('<!DOCTYPE m [<!ENTITY x SYSTEM "file:///etc/passwd">]><mujoco>&x;</mujoco>')
    with pytest.raises(LogFormatError, match="entity"):
        check_scene_xml(p)


# -- a fuzz of the folder ------------------------------------------------------------------------

JSON_VALUES = st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
                           lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=5), c, max_size=3),
                           max_leaves=8)
KNOWN = ["motion", "robot", "height", "push", "push_time", "dt", "duration", "liftoff_height", "support_side"]
MEMBERS = ["t", "phase", "com", "contact", "q", "residual", "residual_names", "phase_names", "mass", "schema_version"]
ARRAYS = st.one_of(
    st.just(None),
    st.sampled_from([np.zeros(0), np.zeros((50, 0)), np.zeros((3, 3, 3)), np.array("x"), np.array([b"b"]),
                     np.full(50, np.nan), np.arange(50.0), np.ones((50, 3), dtype=np.int8), np.array(7),
                     np.zeros(50, dtype=complex), np.array(["a" * 300])]),
)


@st.composite
def mutations(draw):
    return {"config": draw(st.dictionaries(st.sampled_from(KNOWN + ["extra"]), JSON_VALUES, max_size=3)),
            "metrics": draw(st.dictionaries(st.sampled_from(["status", "reason", "stage", "wall_time_s"]),
                                            JSON_VALUES, max_size=2)),
            "log": draw(st.dictionaries(st.sampled_from(MEMBERS + ["junk"]), ARRAYS, max_size=3)),
            "cut": draw(st.one_of(st.none(), st.integers(0, 4000)))}


def test_fuzz_the_run_folder_readers(run, capsys):
    with np.load(run / "log.npz") as z:
        base = {k: z[k] for k in z.files}
    cfg = json.loads((run / "config.json").read_text())
    met = json.loads((run / "metrics.json").read_text())
    count = {"n": 0, "ok": 0}

    @settings(max_examples=300, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(mutations())
    def one(mut):
        with tempfile.TemporaryDirectory() as tmp:
            d = Path(tmp)
            arrays = {**base, **mut["log"]}
            np.savez_compressed(d / "log.npz", **{k: v for k, v in arrays.items() if v is not None})
            if mut["cut"] is not None:
                data = (d / "log.npz").read_bytes()
                (d / "log.npz").write_bytes(data[:mut["cut"]])
            (d / "config.json").write_text(json.dumps({**cfg, **mut["config"]}, allow_nan=True))
            (d / "metrics.json").write_text(json.dumps({**met, **mut["metrics"]}, allow_nan=True))
            try:
                load_log(d)
                loaded = True
            except LogFormatError as exc:
                assert "\n" not in str(exc)
                loaded = False
            rc = main(["metrics", str(d)])
            got = capsys.readouterr()
            assert "Traceback" not in got.err and rc in (0, 2), got.err
            assert rc == 0 or len(got.err.splitlines()) == 1, got.err
            count["n"] += 1
            count["ok"] += loaded and rc == 0

    one()
    assert count["n"] >= 300 and 0 < count["ok"] < count["n"]
