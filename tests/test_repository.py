"""The repository stands alone: it cites only documents it contains.

Every background fact the code relies on is in ``docs/`` (thesis.md, mavlink.md, f16.md). No
tracked text file may point at notes kept outside the repository, and every docs/<name>.md
cited anywhere must exist, with the numbered section a citation names (a docs/<name>.md
followed by "§5.2" needs a heading "5.2" in that document).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Names of the notes that lived outside the repository, and paths that lead out of it. Written
#: in pieces so that this file does not match itself.
FORBIDDEN = (
    "THESIS" + "_NOTES",
    "MAVLINK" + "_NOTES",
    "F16" + "_NOTES",
    "ARCHITECTURE" + ".md",
    "STYLE" + ".md",
    "../" + "shared",
    "/work/" + "shared",
    "shared/" + "seed",
)
#: ``shared/`` followed by a name in capitals and ``.md``, as the outside notes were named.
OUTSIDE_NOTE = re.compile(r"\bshared/[A-Z][A-Z0-9_]*\.md")
#: A citation of a project document: docs/<name>.md, optionally followed by a section "§5.2".
DOC_CITATION = re.compile(r"\bdocs/([\w.-]+?)\.md(?:,?\s*§\s*(\d+(?:\.\d+)*))?")
#: A numbered heading of a document: "## 5. Title" or "### 5.2 Title".
NUMBERED_HEADING = re.compile(r"^#{2,6}\s+(\d+(?:\.\d+)*)\.?\s", flags=re.MULTILINE)
#: File types never read as text.
BINARY_SUFFIXES = {".png", ".jpg", ".jpeg", ".gif", ".rrd", ".tlog", ".npz", ".npy", ".pdf"}


def tracked_files() -> list[Path]:
    """The files git tracks (a plain walk of the tree when this is not a git checkout)."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, timeout=60
        ).stdout
        names = [n for n in out.decode("utf-8", "surrogateescape").split("\0") if n]
    except (OSError, subprocess.SubprocessError):
        skip = {".git", ".venv", "__pycache__"}
        names = [
            str(p.relative_to(ROOT))
            for p in ROOT.rglob("*")
            if p.is_file()
            and not skip.intersection(p.relative_to(ROOT).parts)
            and not any(part.endswith(".egg-info") for part in p.relative_to(ROOT).parts)
        ]
    return [ROOT / n for n in names]


def text_files() -> dict[str, str]:
    """Relative path -> text of every tracked text file (binaries and vanished files left out)."""
    texts = {}
    for path in tracked_files():
        if path.suffix.lower() in BINARY_SUFFIXES or not path.is_file():
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue
        try:
            texts[str(path.relative_to(ROOT))] = data.decode("utf-8")
        except UnicodeDecodeError:
            continue
    return texts


def outside_references(texts: dict[str, str]) -> list[str]:
    found = []
    for name, text in texts.items():
        for lineno, line in enumerate(text.splitlines(), start=1):
            hits = [f for f in FORBIDDEN if f in line] + OUTSIDE_NOTE.findall(line)
            found += [f"{name}:{lineno}: {hit!r} in {line.strip()!r}" for hit in hits]
    return found


def broken_doc_citations(texts: dict[str, str]) -> list[str]:
    sections: dict[str, set[str] | None] = {}
    broken = []
    for name, text in texts.items():
        for lineno, line in enumerate(text.splitlines(), start=1):
            for match in DOC_CITATION.finditer(line):
                doc, section = match.group(1), match.group(2)
                if doc not in sections:
                    path = ROOT / "docs" / f"{doc}.md"
                    sections[doc] = (
                        set(NUMBERED_HEADING.findall(path.read_text(encoding="utf-8")))
                        if path.is_file()
                        else None
                    )
                where = f"{name}:{lineno}: {match.group(0)!r}"
                if sections[doc] is None:
                    broken.append(f"{where}: docs/{doc}.md does not exist")
                elif section is not None and section not in sections[doc]:
                    broken.append(f"{where}: docs/{doc}.md has no section {section}")
    return broken


def test_the_project_documents_exist():
    for doc in ("thesis", "mavlink", "f16"):
        text = (ROOT / "docs" / f"{doc}.md").read_text(encoding="utf-8")
        assert NUMBERED_HEADING.findall(text), f"docs/{doc}.md has no numbered sections to cite"


def test_no_tracked_file_cites_notes_outside_the_repository():
    texts = text_files()
    assert "README.md" in texts and "pyproject.toml" in texts  # the scan sees the files
    found = outside_references(texts)
    assert not found, "cite docs/ instead (docs/thesis.md, docs/mavlink.md, docs/f16.md):\n" + (
        "\n".join(found)
    )


def test_every_cited_document_and_section_exists():
    broken = broken_doc_citations(text_files())
    assert not broken, "\n".join(broken)


def test_the_checks_find_what_they_look_for():
    planted = {
        "a.py": "# see " + "THESIS" + "_NOTES ch. 5\n",
        "b.md": "[notes](../" + "shared/F16" + "_NOTES.md)\n",
        "c.py": "# docs/" + "no_such_document.md §1\n",
        "d.py": "# docs/" + "thesis.md §99.9\n",
        "e.py": "# docs/thesis.md §5.2, docs/f16.md §7 and docs/mavlink.md\n",
    }
    # b.md: the note's name, the path out of the repository, and shared/ with a note's name
    assert [hit.split(":")[0] for hit in outside_references(planted)] == ["a.py"] + ["b.md"] * 3
    broken = broken_doc_citations(planted)
    assert [b.split(":")[0] for b in broken] == ["c.py", "d.py"]
