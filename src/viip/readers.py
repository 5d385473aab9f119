"""Reading what a run folder holds, within bounds: nothing is read before it is known to be
small enough and of the right kind.

- ``.npz`` archives: :func:`npz_headers` reads only the ``.npy`` headers (shape, dtype) of
  the members; :func:`read_npz_members` then reads the members asked for, each checked
  against its header (the caller bounds the shapes first: ``viip.log.load_log``).
- JSON files: :func:`read_json` refuses a file over ``MAX_JSON_BYTES`` or nested deeper than
  ``MAX_JSON_DEPTH``, or that is not an object; :func:`check_types` checks the keys viip reads
  by type (a number is a finite int or float, never a bool or null).
- ``scene.xml`` (an MJCF a run folder may hold to replay its robot): :func:`check_scene_xml`
  refuses DTDs and entities, and every include, mesh, texture or asset path that is
  absolute, climbs with ``..`` or resolves (symlinks followed) outside the folder.

Every refusal is a :class:`viip.errors.LogFormatError` with a one-line message naming the
file and what is wrong.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree

import numpy as np

from .errors import LogFormatError

MAX_JSON_BYTES = 4 * 1024 * 1024
MAX_JSON_DEPTH = 32
MAX_XML_BYTES = 32 * 1024 * 1024
MAX_INCLUDE_DEPTH = 8
#: an archive with more members than this is not a run log
MAX_MEMBERS = 4096

#: check_types' kinds
NUMBER, NUMBER_OR_NULL, STRING, OBJECT = "number", "number or null", "string", "object"


# -- npz ----------------------------------------------------------------------------------------
def npz_headers(path: Path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """{member name: (shape, dtype)} of the ``.npy`` members of an ``.npz``, from their
    headers alone (no data is read)."""
    out = {}
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            if len(infos) > MAX_MEMBERS:
                raise LogFormatError(f"{path}: {len(infos)} members; a run log has at most {MAX_MEMBERS}")
            for info in infos:
                if not info.filename.endswith(".npy"):
                    continue
                with zf.open(info) as f:
                    version = np.lib.format.read_magic(f)
                    read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                            else np.lib.format.read_array_header_2_0)
                    shape, _, dtype = read(f)
                out[info.filename[:-4]] = (tuple(int(d) for d in shape), np.dtype(dtype))
    except LogFormatError:
        raise
    except Exception as e:  # zipfile.BadZipFile, a bad header, an unknown format version, ...
        raise LogFormatError(f"{path}: not a readable run log ({type(e).__name__}: {_short(e)})") from None
    return out


def read_npz_members(path: Path, headers: dict) -> dict[str, np.ndarray]:
    """The members named in ``headers`` (as :func:`npz_headers` gave them, already bounded),
    read without pickles; each must hold what its header says."""
    out = {}
    try:
        with zipfile.ZipFile(path) as zf:
            for name, (shape, dtype) in headers.items():
                with zf.open(name + ".npy") as f:
                    a = np.lib.format.read_array(f, allow_pickle=False)
                if a.shape != shape or a.dtype != dtype:
                    raise LogFormatError(f"{path}: member {name!r} does not hold what its header says")
                out[name] = a
    except LogFormatError:
        raise
    except Exception as e:  # truncated data, a CRC error, a pickle refused, ...
        raise LogFormatError(f"{path}: not a readable run log ({type(e).__name__}: {_short(e)})") from None
    return out


# -- JSON ---------------------------------------------------------------------------------------
def read_json(path: Path) -> dict:
    """A JSON object from ``path`` ({} if there is no such file), bounded in size and depth."""
    if not path.is_file():
        return {}
    with open(path, "rb") as f:
        data = f.read(MAX_JSON_BYTES + 1)
    if len(data) > MAX_JSON_BYTES:
        raise LogFormatError(f"{path}: larger than {MAX_JSON_BYTES // 1024 // 1024} MB; not a viip run file")
    try:
        obj = json.loads(data.decode("utf-8"))
    except RecursionError:
        raise LogFormatError(f"{path}: nested deeper than {MAX_JSON_DEPTH} levels") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise LogFormatError(f"{path}: invalid JSON ({_short(e)})") from None
    if not isinstance(obj, dict):
        raise LogFormatError(f"{path}: expected a JSON object, got {type(obj).__name__}")
    if _depth(obj) > MAX_JSON_DEPTH:
        raise LogFormatError(f"{path}: nested deeper than {MAX_JSON_DEPTH} levels")
    return obj


def _depth(obj) -> int:
    """Nesting depth of lists and objects, without recursion."""
    deepest, todo = 0, [(obj, 1)]
    while todo:
        o, d = todo.pop()
        deepest = max(deepest, d)
        if d > MAX_JSON_DEPTH:
            break
        children = o.values() if isinstance(o, dict) else o if isinstance(o, list) else ()
        todo.extend((c, d + 1) for c in children if isinstance(c, (dict, list)))
    return deepest


def check_types(obj: dict, types: dict, where: str) -> None:
    """Every key of ``types`` present in ``obj`` has its kind: NUMBER (finite int or float,
    not bool, not null), NUMBER_OR_NULL, STRING, OBJECT, or a tuple of allowed strings."""
    for key, kind in types.items():
        if key not in obj:
            continue
        v = obj[key]
        if isinstance(kind, tuple):
            ok, want = isinstance(v, str) and v in kind, "one of " + ", ".join(kind)
        elif kind in (NUMBER, NUMBER_OR_NULL):
            ok = (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)) or \
                (v is None and kind == NUMBER_OR_NULL)
            want = "a finite number" + (" or null" if kind == NUMBER_OR_NULL else "")
        elif kind == STRING:
            ok, want = isinstance(v, str) and len(v) <= 4096, "a string"
        else:
            ok, want = isinstance(v, dict), "an object"
        if not ok:
            raise LogFormatError(f"{where}: {key!r} is {_show(v)}; must be {want}")


# -- scene.xml ----------------------------------------------------------------------------------
def check_scene_xml(path, folder=None) -> None:
    """Refuse an MJCF that could make MuJoCo read outside ``folder`` (default: the file's
    own folder): DTDs and entities; includes, meshes, textures, height fields, skins and
    asset folders given as absolute paths, with ``..``, or resolving outside the folder.
    Included files are checked the same way."""
    path = Path(path)
    folder = Path(path.parent if folder is None else folder).resolve()
    _check_xml(path, folder, 0)


def _check_xml(path: Path, folder: Path, depth: int) -> None:
    if depth > MAX_INCLUDE_DEPTH:
        raise LogFormatError(f"{path}: includes nested deeper than {MAX_INCLUDE_DEPTH}")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_XML_BYTES + 1)
    except OSError as e:
        raise LogFormatError(f"{path}: cannot be read ({e.strerror or e})") from None
    if len(data) > MAX_XML_BYTES:
        raise LogFormatError(f"{path}: larger than {MAX_XML_BYTES // 1024 // 1024} MB")
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise LogFormatError(f"{path}: a DTD or entity declaration; a viip scene has none")
    try:
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as e:
        raise LogFormatError(f"{path}: not valid XML ({_short(e)})") from None
    dirs = {"meshdir": "", "texturedir": "", "assetdir": ""}
    for compiler in root.iter("compiler"):
        for key in dirs:
            if key in compiler.attrib:
                dirs[key] = _inside(compiler.attrib[key], folder, folder, path, f"<compiler {key}>")
    for el in root.iter():
        file = el.attrib.get("file")
        if file is None:
            continue
        if el.tag == "include":
            _check_xml(folder / _inside(file, folder, folder, path, "<include file>"), folder, depth + 1)
            continue
        base = dirs["meshdir"] if el.tag in ("mesh", "skin") else dirs["texturedir"] if el.tag == "texture" else ""
        base = base or dirs["assetdir"]
        _inside(file, folder / base, folder, path, f"<{el.tag} file>")


def _inside(value: str, base: Path, folder: Path, where: Path, what: str) -> str:
    """``value`` as a path relative to ``base`` that stays inside ``folder``; returns it
    relative to ``folder``."""
    p = PurePosixPath(value.replace("\\", "/"))
    if p.is_absolute() or ".." in p.parts or (value[1:3] == ":/" or value[1:3] == ":\\"):
        raise LogFormatError(f"{where}: {what} {value!r} points outside the run folder; "
                             "a scene may only use files inside it")
    real = (base / p).resolve()
    if real != folder and folder not in real.parents:
        raise LogFormatError(f"{where}: {what} {value!r} resolves to '{real}', outside the run folder")
    return str(real.relative_to(folder))


def _short(e) -> str:
    text = " ".join(str(e).split())
    return text if len(text) <= 200 else text[:197] + "..."


def _show(v) -> str:
    text = json.dumps(v)
    return text if len(text) <= 60 else text[:57] + "..."
