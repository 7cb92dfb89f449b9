"""The output folder's manifest: what derive owns there (``MANIFEST.json``), its schema and text.

A non-empty folder is derive's only if its manifest is a regular file that parses and has
the shape :func:`validated_manifest` checks; only the files it lists are ever replaced.
"""

from __future__ import annotations

import errno
import hashlib
import json
import re
from pathlib import Path
from typing import Any

from derive.codegen.latex import page_width
from derive.model.robot import ROBOT_NAME, FileKindError, Source, read_regular_file
from derive.model.text import control_character


class UsageError(ValueError):
    """The request itself is wrong (e.g. an unknown target name)."""


MANIFEST = "MANIFEST.json"


PACKAGE_FILE = "__init__.py"


MAX_MANIFEST_BYTES = 16 << 20


_SHA256 = re.compile(r"[0-9a-f]{64}\Z")


_BUILTIN_KEYS = {"builtin", "parametric"}
_FILE_KEYS = {"file", "base", "tip", "parametric"}


_FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\Z")  # no "..", no hidden names


def read_manifest(out: Path, shown: Path, manifest: str = MANIFEST) -> dict[str, dict]:
    """The ``robots`` table of ``out``'s manifest (``manifest``: ``MANIFEST.json`` for
    ``derive generate``'s folders; other commands name their own, so that no command takes
    another's folder for its own); empty for a new or empty folder.

    Raises:
        UsageError: ``out`` is not empty and has no regular ``manifest`` that parses
            and has the shape :func:`validated_manifest` checks: it is not derive's folder.
    """
    if not out.is_dir() or not any(out.iterdir()):
        return {}
    try:
        data = read_regular_file(out / manifest, MAX_MANIFEST_BYTES, follow_symlinks=False)
        if len(data) > MAX_MANIFEST_BYTES:
            raise ValueError(f"larger than {MAX_MANIFEST_BYTES} bytes")
        return validated_manifest(json.loads(data))["robots"]
    except FileNotFoundError:
        reason = f"it has no {manifest}"
    except OSError as error:
        reason = f"its {manifest} " + ("is a symbolic link" if error.errno == errno.ELOOP
                                        else f"cannot be read ({error.strerror})")
    except FileKindError as error:
        reason = f"its {manifest} is {error}"
    except ValueError as error:
        reason = f"its {manifest} is not derive's manifest: {_shorter(str(error))}"
    except RecursionError:
        reason = f"its {manifest} is not derive's manifest: nested too deeply"
    raise UsageError(f"{shown}: not a derive output folder ({reason}); nothing was changed. "
                     "Choose an empty or new folder")


def validated_manifest(document: Any) -> dict[str, Any]:
    """``document`` if it has the shape of derive's manifest, else ValueError saying where not.

    The shape: ``{"generator": {name: version}, "robots": {robot: {"source": str,
    "sha256": hex, "files": {path: hex}, "latex_width"?: str, "origin"?: origin}}}`` (the
    width a preset name or pt; the origin as :func:`validate_origin`
    checks it, absent in an earlier derive's manifest), robot names as in robot files, every
    file path a relative POSIX path inside its robot's folder (no ``..``, no leading ``/`` or
    dot).
    """
    if not isinstance(document, dict) or set(document) != {"generator", "robots"}:
        raise ValueError("expected an object with the keys 'generator' and 'robots'")
    generator, robots = document["generator"], document["robots"]
    if not isinstance(generator, dict) or not all(
            isinstance(value, str) for value in generator.values()):
        raise ValueError("'generator': expected an object of version strings")
    if not isinstance(robots, dict):
        raise ValueError("'robots': expected an object of robot entries")
    for name, entry in robots.items():
        if not ROBOT_NAME.match(name):
            raise ValueError("'robots': expected robot names matching [a-z][a-z0-9_]*, "
                             f"got {_shorter(repr(name))}")
        where = f"'robots'.{name}"
        if not isinstance(entry, dict) or set(entry) - {"latex_width", "origin"} != {
                "source", "sha256", "files"}:
            raise ValueError(f"{where}: expected an object with the keys 'files', 'sha256', "
                             "'source' and optionally 'latex_width' and 'origin'")
        if "origin" in entry:
            validate_origin(entry["origin"], where)
        if "latex_width" in entry:
            if not isinstance(entry["latex_width"], str):
                raise ValueError(f"{where}: 'latex_width': expected a string")
            page_width(entry["latex_width"])  # ValueError naming what is expected
        if not isinstance(entry["source"], str) or not _is_sha256(entry["sha256"]):
            raise ValueError(f"{where}: expected a 'source' string and a 'sha256' of 64 hex digits")
        if not isinstance(entry["files"], dict):
            raise ValueError(f"{where}: 'files': expected an object of paths to sha256 digests")
        for path, digest in entry["files"].items():
            parts = path.split("/")
            if parts[0] != name or len(parts) < 2 or not all(map(_FILE_NAME.match, parts[1:])):
                raise ValueError(f"{where}: 'files': expected paths inside the folder {name}/, "
                                 f"got {_shorter(repr(path))}")
            if not _is_sha256(digest):
                raise ValueError(f"{where}: 'files': expected sha256 digests of 64 hex digits")
    return document


def origin_record(source: Source) -> dict[str, Any]:
    """The manifest's ``origin`` of a robot loaded from ``source``."""
    if source.builtin:
        return {"builtin": Path(source.path).stem, "parametric": source.parametric}
    return {"file": source.path, "base": source.base, "tip": source.tip,
            "parametric": source.parametric}


def validate_origin(origin: Any, where: str) -> None:
    """ValueError saying what is wrong unless ``origin`` has one of the two shapes."""
    expected = (f"{where}: 'origin': expected {{'builtin': name, 'parametric': bool}} or "
                "{'file': path, 'base': link or null, 'tip': link or null, 'parametric': bool}")
    if (not isinstance(origin, dict) or set(origin) not in (_BUILTIN_KEYS, _FILE_KEYS)
            or not isinstance(origin["parametric"], bool)):
        raise ValueError(expected)
    if "builtin" in origin:
        if not isinstance(origin["builtin"], str) or not ROBOT_NAME.match(origin["builtin"]):
            raise ValueError(expected)
        return
    texts = [origin["file"], *(origin[key] for key in ("base", "tip") if origin[key] is not None)]
    if not all(isinstance(text, str) and text and control_character(text) is None for text in texts):
        raise ValueError(expected)


def _shorter(text: str) -> str:
    return text if len(text) <= 80 else text[:77] + "..."


def _is_sha256(value: Any) -> bool:
    return isinstance(value, str) and _SHA256.match(value) is not None


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
