#!/usr/bin/env python3
"""Write the LDraw starter library `assets/ldraw/` from the official `complete.zip`.

Usage: python3 scripts/ldraw-starter.py PATH/TO/complete.zip

The starter library holds every library file that the test models in
`tests/data/ldraw/` use and every part listed in `assets/ldraw/parts.txt`, with every
subpart, primitive and texture those reference in turn (the closure of their type-1
references), plus `LDConfig.ldr` and the licence texts, laid out like the official
library and with the zip's file-name case. It then writes
`assets/ldraw/MANIFEST.sha256` (`sha256  path` lines, sorted by path) and prints the
file count and size. The same zip and lists give the same bytes.

Lookup rules, the same as `tests/starter_library.rs` checks: a type-1 line
`1 colour x y z a b c d e f g h i file` names the file that is everything after its
fourteenth field (spaces allowed), with `\\` or `/` as the separator, ignoring case,
looked up in `parts/` then `p/` (so `s\\x.dat` is `parts/s/x.dat` and `48\\x.dat` is
`p/48/x.dat`). Lines of the texture extension `0 !: ...` count like the line after the
prefix, and `0 !TEXMAP START|NEXT` lines name a picture in `parts/textures/` or
`textures/`. Inside a model (`.mpd`/`.ldr`), a name that matches one of its own
`0 FILE` sections refers to that section, not to the library.

Only the standard library is used (zipfile, hashlib).
"""

import hashlib
import os
import shutil
import sys
import zipfile

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
OUT = os.path.join(ROOT, "assets", "ldraw")
PART_LIST = os.path.join(OUT, "parts.txt")
MODELS = os.path.join(ROOT, "tests", "data", "ldraw")
MANIFEST = "MANIFEST.sha256"
# Files written here by hand, not copied from the zip: neither in the manifest nor removed.
OWN_FILES = {"README.md", "parts.txt", MANIFEST, ".gitattributes"}
TOP_FILES = ["LDConfig.ldr", "CAreadme.txt", "CAlicense.txt", "CAlicense4.txt"]
SEARCH = ["parts/", "p/"]
TEXTURE_SEARCH = ["parts/textures/", "textures/"]
# Numbers on a `0 !TEXMAP START|NEXT` line before the picture name, by projection.
TEXMAP_NUMBERS = {"PLANAR": 9, "CYLINDRICAL": 10, "SPHERICAL": 11}
ZIP_TOP = "ldraw/"


class Failure(Exception):
    """A one-line reason to stop."""


def lines_of(data):
    """The text lines of a file's bytes, whatever their encoding and line ends."""
    return data.decode("utf-8", errors="replace").splitlines()


def referenced_name(line):
    """The file a type-1 line places, or None when the line is not type 1."""
    fields = line.split(None, 14)
    if len(fields) < 15 or fields[0] != "1":
        return None
    return fields[14].strip()


def texture_name(line):
    """The picture a `!TEXMAP START|NEXT` line (without its `0`) names, or None."""
    fields = line.split()
    if len(fields) < 3 or fields[0] != "!TEXMAP" or fields[1] not in ("START", "NEXT"):
        return None
    count = TEXMAP_NUMBERS.get(fields[2])
    if count is None:
        return None
    rest = fields[3 + count :]
    if not rest:
        return None
    # The name may be quoted and hold spaces; a GLOSSMAP picture may follow it.
    text = " ".join(rest)
    if text.startswith('"'):
        end = text.find('"', 1)
        return text[1:end] if end > 0 else None
    return rest[0]


def references(data):
    """(kind, name) for every file that the lines of one library file reference."""
    found = []
    for raw in lines_of(data):
        line = raw.strip()
        if line.startswith("0 !:"):
            line = line[len("0 !:") :].strip()
        name = referenced_name(line)
        if name is not None:
            found.append(("file", name))
            continue
        if line.startswith("0 ") or line == "0":
            tex = texture_name(line[1:].strip())
            if tex is not None:
                found.append(("texture", tex))
    return found


def normal(name):
    """A reference as a lower-case path with `/` separators."""
    return name.replace("\\", "/").lower()


class Library:
    """The files of complete.zip, found case-insensitively under its `ldraw/` folder."""

    def __init__(self, path):
        try:
            self.zip = zipfile.ZipFile(path)
        except (OSError, zipfile.BadZipFile) as err:
            raise Failure(f"{path}: cannot read the zip: {err}")
        self.by_lower = {}
        for info in self.zip.infolist():
            if info.is_dir() or not info.filename.startswith(ZIP_TOP):
                continue
            rel = info.filename[len(ZIP_TOP) :]
            key = rel.lower()
            if key in self.by_lower:
                raise Failure(f"{path}: two files differ only in case: {rel}")
            self.by_lower[key] = rel
        if "ldconfig.ldr" not in self.by_lower:
            raise Failure(f"{path}: no {ZIP_TOP}LDConfig.ldr: not an LDraw complete.zip")

    def find(self, kind, name):
        """The library path (zip case) a reference names, or None."""
        folders = TEXTURE_SEARCH if kind == "texture" else SEARCH
        for folder in folders:
            rel = self.by_lower.get(folder + normal(name))
            if rel is not None:
                return rel
        return None

    def read(self, rel):
        return self.zip.read(ZIP_TOP + rel)


def model_roots():
    """(where, name) for every library reference the test models make."""
    roots = []
    for file in sorted(os.listdir(MODELS)):
        if not file.lower().endswith((".mpd", ".ldr")):
            continue
        with open(os.path.join(MODELS, file), "rb") as f:
            text = lines_of(f.read())
        sections = set()
        for line in text:
            fields = line.split(None, 2)
            if len(fields) == 3 and fields[0] == "0" and fields[1] == "FILE":
                sections.add(normal(fields[2].strip()))
        for number, line in enumerate(text, 1):
            name = referenced_name(line.strip())
            if name is not None and normal(name) not in sections:
                roots.append((f"tests/data/ldraw/{file}:{number}", name))
    if not roots:
        raise Failure("tests/data/ldraw: no models with library references found")
    return roots


def listed_parts():
    """(where, name) for every part in parts.txt."""
    roots = []
    try:
        with open(PART_LIST, encoding="utf-8") as f:
            text = f.read().splitlines()
    except OSError as err:
        raise Failure(f"assets/ldraw/parts.txt: {err.strerror}")
    for number, line in enumerate(text, 1):
        name = line.split("#", 1)[0].strip()
        if name:
            roots.append((f"assets/ldraw/parts.txt:{number}", name))
    return roots


def closure(library, models, listed):
    """Every library path (zip case) the roots reach, with the top-level files."""
    wanted = set()
    for name in TOP_FILES:
        rel = library.by_lower.get(name.lower())
        if rel is None:
            raise Failure(f"the zip has no {ZIP_TOP}{name}")
        wanted.add(rel)
    for where, name in listed:
        rel = library.by_lower.get("parts/" + normal(name))
        if rel is None or "/" in normal(name):
            raise Failure(f"{where}: {name} is not a part in the zip's parts/ folder")
    stack = []
    for where, name in models + listed:
        rel = library.find("file", name)
        if rel is None:
            raise Failure(f"{where}: {name} is not in the library")
        stack.append(rel)
    while stack:
        rel = stack.pop()
        if rel in wanted:
            continue
        wanted.add(rel)
        for kind, name in references(library.read(rel)):
            found = library.find(kind, name)
            if found is None:
                raise Failure(f"{rel}: references {name}, which is not in the library")
            if found not in wanted:
                stack.append(found)
    return sorted(wanted)


def clear_output():
    """Remove what an earlier run copied, keeping the hand-written files."""
    os.makedirs(OUT, exist_ok=True)
    for entry in sorted(os.listdir(OUT)):
        if entry in OWN_FILES:
            continue
        path = os.path.join(OUT, entry)
        if os.path.isdir(path):
            shutil.rmtree(path)
        else:
            os.remove(path)


def main(argv):
    if len(argv) != 2:
        raise Failure("usage: python3 scripts/ldraw-starter.py PATH/TO/complete.zip")
    library = Library(argv[1])
    files = closure(library, model_roots(), listed_parts())
    clear_output()
    manifest = []
    total = 0
    for rel in files:
        data = library.read(rel)
        target = os.path.join(OUT, *rel.split("/"))
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with open(target, "wb") as f:
            f.write(data)
        manifest.append(f"{hashlib.sha256(data).hexdigest()}  {rel}\n")
        total += len(data)
    with open(os.path.join(OUT, MANIFEST), "w", encoding="utf-8", newline="\n") as f:
        f.writelines(manifest)
    counts = {}
    for rel in files:
        sub = "/".join(rel.split("/")[:-1]) or "."
        counts[sub] = counts.get(sub, 0) + 1
    detail = ", ".join(f"{sub}/ {n}" for sub, n in sorted(counts.items()))
    print(f"assets/ldraw: {len(files)} files, {total:,} bytes ({total / 1e6:.2f} MB): {detail}")


if __name__ == "__main__":
    try:
        main(sys.argv)
    except Failure as err:
        print(f"ldraw-starter: {err}", file=sys.stderr)
        sys.exit(1)
