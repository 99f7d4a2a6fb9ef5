"""docs/ stays true to the code: the CLI flag tables match the parser, every relative link, anchor,
`mw_lib.xxx` path and repository file the pages name resolves, the observation tables match the
tasks' layouts, and nothing under mw_lib/ cites the external DESIGN.md any more."""

from __future__ import annotations

import ast
import importlib.util
import re
from functools import lru_cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
DOC_FILES = sorted(DOCS.glob("*.md"))
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
MODULE_PATH = re.compile(r"\bmw_lib(?:\.[A-Za-z_]\w*)+")
# Repository paths named in backticks, e.g. `results/tables/table1_rhythm_sync.md`.
REPO_PATH = re.compile(r"`((?:mw_lib|results|data|docs|notebooks|tools|tests|environment)/[^`\s]*)`")
# Paths that are rebuilt or written by runs, not committed: not checked.
UNCHECKED_PREFIXES = ("data/generated/", "data/cache/", "runs/", "scratch/")


def _make_cli_doc():
    spec = importlib.util.spec_from_file_location("make_cli_doc", REPO / "tools" / "make_cli_doc.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _prose(path: Path) -> str:
    """The page without its fenced code blocks."""
    return FENCE.sub("", path.read_text())


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


@lru_cache(maxsize=None)
def _anchors(path: Path) -> frozenset:
    seen, out = {}, set()
    for line in _prose(path).splitlines():
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        slug = _slug(m.group(1))
        n = seen.get(slug, 0)
        out.add(slug if n == 0 else f"{slug}-{n}")
        seen[slug] = n + 1
    return frozenset(out)


def test_docs_exist():
    names = {p.name for p in DOC_FILES}
    assert {"README.md", "conventions.md", "metrics.md", "protocols.md", "cli.md",
            "beat_tracking.md"} <= names


def test_cli_flag_tables_match_the_parser():
    section = _make_cli_doc().generate()
    assert section in (DOCS / "cli.md").read_text(), (
        "docs/cli.md's flag tables differ from `python -m mw_lib`'s parser: run "
        "`python tools/make_cli_doc.py --write` (and describe new commands' JSON keys)")


def test_every_command_has_its_json_keys():
    from mw_lib.cli import build_parser

    tool = _make_cli_doc()
    text = (DOCS / "cli.md").read_text()
    missing = [name for name, _, _ in tool.subcommands(build_parser())
               if f"### `{name}` JSON keys" not in text]
    assert not missing, f"docs/cli.md has no '### `NAME` JSON keys' section for {missing}"


def test_generated_section_replaces_cleanly():
    tool = _make_cli_doc()
    doc = f"before\n{tool.BEGIN}\nold\n{tool.END}\nafter\n"
    assert tool.replace_section(doc, "NEW\n") == "before\nNEW\nafter\n"
    with pytest.raises(ValueError):
        tool.replace_section("no markers", "NEW\n")


@pytest.mark.parametrize("page", DOC_FILES, ids=lambda p: p.name)
def test_relative_links_and_anchors_resolve(page):
    broken = []
    for target in LINK.findall(_prose(page)):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path_part, _, fragment = target.partition("#")
        dest = (page.parent / path_part).resolve() if path_part else page
        if not dest.exists():
            broken.append(f"{target} (no {dest.relative_to(REPO) if dest.is_relative_to(REPO) else dest})")
        elif fragment and dest.suffix == ".md" and fragment not in _anchors(dest):
            broken.append(f"{target} (no heading #{fragment} in {dest.name})")
    assert not broken, f"{page.name}: broken links {broken}"


@lru_cache(maxsize=None)
def _top_level_names(source_file: Path) -> dict:
    """{name: class body names (a set) or None} of a module's top-level definitions."""
    tree = ast.parse(source_file.read_text())
    names = {}

    def body_names(node):
        out = set()
        for item in node.body:
            if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                out.add(item.name)
            elif isinstance(item, ast.Assign):
                out |= {t.id for t in item.targets if isinstance(t, ast.Name)}
            elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                out.add(item.target.id)
        return out

    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names[node.name] = body_names(node)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            names[node.name] = None
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                for n in ast.walk(t):
                    if isinstance(n, ast.Name):
                        names[n.id] = None
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[node.target.id] = None
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            for alias in node.names:
                names[(alias.asname or alias.name).split(".")[0]] = None
    return names


def _resolve_module_path(dotted: str) -> str | None:
    """None when `dotted` names a module of mw_lib (and attributes it defines), else why not.

    A module path of before the reorganization (`mw_lib.train...`, mw_lib._aliases.ALIASES) is
    read as its new module's: it still imports (command help texts name some)."""
    from mw_lib._aliases import ALIASES

    for old in sorted(ALIASES, key=len, reverse=True):
        if dotted == old or dotted.startswith(old + "."):
            dotted = ALIASES[old] + dotted[len(old):]
            break
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        base = REPO.joinpath(*parts[:i])
        source = base.with_suffix(".py") if base.with_suffix(".py").is_file() else base / "__init__.py"
        if source.is_file():
            rest = parts[i:]
            break
    else:
        return "no such module"
    if not rest:
        return None
    names = _top_level_names(source)
    if rest[0] not in names:
        return f"{'.'.join(parts[:i])} defines no {rest[0]}"
    members = names[rest[0]]
    if len(rest) > 1 and members is not None and rest[1] not in members:
        return f"class {rest[0]} has no {rest[1]}"
    return None


@pytest.mark.parametrize("page", DOC_FILES, ids=lambda p: p.name)
def test_module_paths_resolve(page):
    text = page.read_text()
    bad = {}
    for dotted in sorted(set(MODULE_PATH.findall(text))):
        why = _resolve_module_path(dotted)
        if why:
            bad[dotted] = why
    assert not bad, f"{page.name} names module paths that do not resolve: {bad}"


@pytest.mark.parametrize("page", DOC_FILES, ids=lambda p: p.name)
def test_repository_paths_exist(page):
    missing = []
    for path in sorted(set(REPO_PATH.findall(page.read_text()))):
        if path.startswith(UNCHECKED_PREFIXES) or any(ch in path for ch in "<>{}*"):
            continue
        if not (REPO / path.rstrip("/")).exists():
            missing.append(path)
    assert not missing, f"{page.name} names files that do not exist: {missing}"


def test_observation_tables_match_the_tasks():
    from mw_lib.tasks import phase_modulation, phase_tracking

    text = (DOCS / "conventions.md").read_text()
    for layout in (phase_tracking.OBSERVATION_LAYOUT, phase_modulation.OBSERVATION_LAYOUT):
        start = 0
        for name, size in layout.items():
            span = f"{start}" if size == 1 else f"{start}-{start + size - 1}"
            assert f"| {span} | `{name}` | {size} |" in text, (
                f"docs/conventions.md lacks the row '| {span} | `{name}` | {size} |'")
            start += size


def test_no_module_cites_design_md():
    citing = []
    for path in (REPO / "mw_lib").rglob("*"):
        if not path.is_file() or "__pycache__" in path.parts or path.suffix == ".pyc":
            continue
        if b"DESIGN.md" in path.read_bytes():
            citing.append(str(path.relative_to(REPO)))
    assert not citing, f"these files still cite DESIGN.md (cite docs/ instead): {citing}"


def test_readme_layout_lists_every_package():
    readme = (REPO / "README.md").read_text()
    start = readme.index("## Repository layout")
    end = readme.index("\n## ", start + 1)
    layout = readme[start:end]
    packages = sorted(p.parent.relative_to(REPO / "mw_lib").as_posix()
                      for p in (REPO / "mw_lib").rglob("__init__.py")
                      if "__pycache__" not in p.parts and p.parent != REPO / "mw_lib")
    missing = [p for p in packages if f"{p.split('/')[-1]}/" not in layout]
    assert not missing, f"README's layout map does not list the packages {missing}"
    assert "docs/" in layout
