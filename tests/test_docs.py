"""The README and the manual in docs/ stay true to the repository.

Checked on ``README.md`` and ``docs/*.md`` (not ``docs/design/``, which
``interarea design`` generates):

* every relative link and image resolves to a file inside the repository, and
  an anchor (``page.md#heading``) to a heading of that page, slugged as GitHub
  does;
* every code span that looks like a repository path (``design/grid/case.py``,
  ``bridge/scenarios/paper_fault.yaml``, ``tests/test_x.py::test_y``) exists;
  a bare source-file name (``lmi_hinf.py``) exists somewhere in the tree; a
  module name (``interarea.design.grid.casegen``, optionally with an attribute)
  resolves through ``pyproject.toml``'s ``package-dir``;
* every ``interarea ...`` command line (in a code span or a code block) names a
  subcommand that exists and options that subcommand has, and every ``make X``
  a target of the Makefile;
* ``docs/cli.md`` has a section for every command, listing exactly the
  options its parser has;
* the README is at most 10 KB and links every page of the manual.

The last tests show the checks are live: in a copy of the repository, one
broken reference of each kind is reported, and only it.
"""

from __future__ import annotations

import argparse
import ast
import re
import shlex
import shutil
import tomllib
from pathlib import Path

import pytest

from interarea.main import build_parser

REPO = Path(__file__).resolve().parents[1]
README_MAX_BYTES = 10240

#: Top-level folders and files whose names start a repository path in the docs.
TOP_LEVEL = ("core", "design", "plant_fmu", "wire", "controllers", "bridge", "sweep", "cli", "tests", "bench",
             "docs", "recordings", ".ci", "Makefile", "pyproject.toml", "README.md")
#: Bare file names of these kinds must be a file of the tree (generated outputs have other kinds).
SOURCE_SUFFIXES = (".py", ".c", ".h")
#: Folders never searched for a bare file name.
NOT_SOURCE = {".venv", ".git", "out", "build", "__pycache__", ".pytest_cache"}

FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.M | re.S)
CODE_SPAN = re.compile(r"(`+)(.+?)\1", re.S)
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*#*\s*$", re.M)
PATH_TOKEN_STRIP = "()[]{},;:.'\"“”‘’"


def doc_files(root: Path) -> list[Path]:
    """The README and the pages of the manual (``docs/*.md``) under ``root``."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def split_code(text: str) -> tuple[str, list[str], list[str]]:
    """``text`` without code, its fenced code blocks and its inline code spans (newlines as spaces)."""
    blocks = [m.group(0) for m in FENCE.finditer(text)]
    prose = FENCE.sub("", text)
    spans = [" ".join(m.group(2).split()) for m in CODE_SPAN.finditer(prose)]
    return CODE_SPAN.sub("", prose), blocks, spans


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)   # a link shows its text
    text = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every heading anchor of a Markdown page (repeated headings get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    for m in HEADING.finditer(FENCE.sub("", page.read_text())):
        s = slug(m.group(2))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def link_problems(root: Path) -> list[str]:
    """Relative links and images of the docs that do not resolve inside ``root``."""
    problems = []
    for doc in doc_files(root):
        prose, _, _ = split_code(doc.read_text())
        for target in LINK.findall(prose):
            if re.match(r"[a-z][a-z0-9+.-]*:", target):   # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            dest = (doc.parent / path).resolve() if path else doc
            where = f"{doc.relative_to(root)}: ({target})"
            if not dest.is_relative_to(root.resolve()):
                problems.append(f"{where} leaves the repository")
            elif not dest.exists():
                problems.append(f"{where} does not exist")
            elif anchor and (dest.suffix != ".md" or anchor not in anchors(dest)):
                problems.append(f"{where}: no heading with anchor #{anchor}")
    return problems


def _source_names(root: Path) -> set[str]:
    names = set()
    for p in root.rglob("*"):
        if p.suffix in SOURCE_SUFFIXES and not NOT_SOURCE.intersection(p.relative_to(root).parts):
            names.add(p.name)
    return names


def _module_names(path: Path) -> set[str]:
    """Top-level names a module defines or imports."""
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                names.update(n.id for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
    return names


def _module_problem(root: Path, dotted: str) -> str | None:
    """Why ``interarea.x.y[.attr]`` does not resolve in ``root`` (None when it does)."""
    package_dir = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        pkg = ".".join(parts[:i])
        if pkg in package_dir:
            folder, rest = root / package_dir[pkg], parts[i:]
            break
    else:
        return "no such package"
    if not rest:
        return None
    module = folder / f"{rest[0]}.py"
    if not module.is_file():
        return None if (folder / rest[0] / "__init__.py").is_file() else f"no module {rest[0]} in {folder.name}/"
    if len(rest) > 1 and rest[1] not in _module_names(module):
        return f"{module.relative_to(root)} defines no {rest[1]}"
    return None


def reference_problems(root: Path) -> list[str]:
    """Repository paths, source-file names and module names in code spans that do not exist."""
    problems = []
    sources = _source_names(root)
    for doc in doc_files(root):
        _, _, spans = split_code(doc.read_text())
        for span in spans:
            for raw in span.split():
                token = raw.strip(PATH_TOKEN_STRIP)
                where = f"{doc.relative_to(root)}: `{token}`"
                if re.fullmatch(r"interarea(\.\w+)+(\(.*)?", token):
                    why = _module_problem(root, token.split("(")[0])
                    if why:
                        problems.append(f"{where}: {why}")
                    continue
                if re.search(r"[<>{}|$~=]", token) or "//" in token:
                    continue                                   # a template, a URL, a value
                path = token.split("::")[0]
                first = path.split("/")[0]
                if first in TOP_LEVEL and ("/" in path or first == path):
                    if "*" in path:
                        if not list(root.glob(path)):
                            problems.append(f"{where} matches nothing")
                    elif not (root / path).exists():
                        problems.append(f"{where} does not exist")
                elif "/" not in path and path.endswith(SOURCE_SUFFIXES) and "*" not in path:
                    if path not in sources:
                        problems.append(f"{where}: no such file in the tree")
    return problems


def _subparsers(parser: argparse.ArgumentParser) -> dict:
    """Subcommand name -> parser (argparse has no public way to list them: its actions it is)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def command_lines(root: Path) -> list[tuple[Path, str]]:
    """Every ``interarea ...`` and ``make ...`` command line of the docs: code spans and block lines."""
    lines = []
    for doc in doc_files(root):
        _, blocks, spans = split_code(doc.read_text())
        for block in blocks:
            body = re.sub(r"\\\n\s*", " ", block)           # continuation lines
            lines += [(doc, ln.split(" #")[0].strip()) for ln in body.splitlines()[1:-1]]
        lines += [(doc, s) for s in spans]
    return [(d, ln) for d, ln in lines if re.match(r"(interarea|make)( |$)", ln)]


def command_problems(root: Path) -> list[str]:
    """Subcommands, options and make targets named in the docs that do not exist."""
    parser = build_parser()
    targets = set(re.findall(r"^([\w.-]+):", (root / "Makefile").read_text(), re.M))
    problems = []
    for doc, line in command_lines(root):
        where = f"{doc.relative_to(root)}: `{line}`"
        try:
            words = shlex.split(line)
        except ValueError:                                   # an apostrophe in prose
            words = line.split()
        if words[0] == "make":
            for w in words[1:]:
                if "=" not in w and w not in targets:
                    problems.append(f"{where}: no make target {w}")
            continue
        p = parser
        rest = words[1:]
        while rest and _subparsers(p) and not rest[0].startswith("-"):
            if rest[0].isupper():                            # COMMAND, a placeholder
                p = None
                break
            if rest[0] not in _subparsers(p):
                problems.append(f"{where}: no command {rest[0]!r}")
                p = None
                break
            p = _subparsers(p)[rest[0]]
            rest = rest[1:]
        if p is None:
            continue
        for w in rest:
            opt = w.strip("[]").split("=")[0].rstrip(".,;")
            if re.fullmatch(r"--?[A-Za-z][\w-]*", opt) and opt not in p._option_string_actions:
                problems.append(f"{where}: {p.prog} has no option {opt}")
    return problems


def _leaf_commands(parser: argparse.ArgumentParser, prefix: tuple = ()) -> dict[tuple, argparse.ArgumentParser]:
    subs = _subparsers(parser)
    if not subs:
        return {prefix: parser}
    out = {}
    for name, sub in subs.items():
        out.update(_leaf_commands(sub, prefix + (name,)))
    return out


def _options_of(p: argparse.ArgumentParser) -> set[str]:
    return {o for a in p._actions if not isinstance(a, argparse._HelpAction) for o in a.option_strings}


def cli_reference_problems(root: Path) -> list[str]:
    """``docs/cli.md`` against the parser: a section per command, listing exactly its options.

    A section is a heading ``interarea CMD``; its options are the code spans
    starting with ``-`` in the first cell of its table rows. A row naming the
    *operating-point options* stands for the options of the section of that name.
    """
    text = FENCE.sub("", (root / "docs" / "cli.md").read_text())
    sections = re.split(r"^## ", text, flags=re.M)[1:]
    documented: dict[str, tuple[set, bool]] = {}
    for sec in sections:
        title, _, body = sec.partition("\n")
        opts, shared = set(), False
        for row in re.findall(r"^\|([^|]*)\|", body, re.M):
            shared |= "operating-point options" in row
            for span in CODE_SPAN.findall(row):
                word = span[1].split()[0]
                if word.startswith("-"):
                    opts.add(word)
        documented[title.strip().strip("`")] = (opts, shared)
    shared_opts = documented.get("Operating-point options", (set(), False))[0]
    problems = []
    for words, p in _leaf_commands(build_parser()).items():
        name = "interarea " + " ".join(words)
        if name not in documented:
            problems.append(f"docs/cli.md: no section for {name}")
            continue
        opts, shared = documented[name]
        opts = opts | (shared_opts if shared else set())
        actual = _options_of(p)
        problems += [f"docs/cli.md: {name} has no option {o}" for o in sorted(opts - actual)]
        problems += [f"docs/cli.md: {name}: option {o} not listed" for o in sorted(actual - opts)]
    return problems


def readme_problems(root: Path) -> list[str]:
    """The README over its size, or not linking a page of the manual."""
    readme = root / "README.md"
    problems = []
    size = readme.stat().st_size
    if size > README_MAX_BYTES:
        problems.append(f"README.md: {size} bytes, more than {README_MAX_BYTES}")
    prose, _, _ = split_code(readme.read_text())
    linked = {(root / t.partition("#")[0]).resolve() for t in LINK.findall(prose)}
    for page in doc_files(root)[1:]:
        if page.resolve() not in linked:
            problems.append(f"README.md does not link {page.relative_to(root)}")
    return problems


def test_readme_is_the_front_door():
    assert readme_problems(REPO) == []


def test_links_resolve_inside_the_repository():
    assert link_problems(REPO) == []


def test_paths_and_modules_named_in_the_docs_exist():
    assert reference_problems(REPO) == []


def test_commands_and_options_named_in_the_docs_exist():
    lines = command_lines(REPO)
    assert len(lines) > 30     # the tour, the reference and the examples are all seen
    assert command_problems(REPO) == []


def test_the_cli_reference_lists_every_command_and_option():
    assert cli_reference_problems(REPO) == []


def test_slug_follows_github():
    assert slug("`interarea evaluate`: Tables V–VII") == "interarea-evaluate-tables-vvii"
    assert slug("H∞ synthesis library") == "h-synthesis-library"
    assert slug("The paper's fault with and without control (Figs. 10–11)") == \
        "the-papers-fault-with-and-without-control-figs-1011"


@pytest.fixture
def copy(tmp_path):
    """A copy of the repository's files (no virtual environment, no outputs)."""
    dest = tmp_path / "repo"
    shutil.copytree(REPO, dest, ignore=shutil.ignore_patterns(*NOT_SOURCE, "*.egg-info", "*.fmu"))
    return dest


@pytest.mark.parametrize("page, text, check, expected", [
    pytest.param("README.md", "[the plan](docs/no_such_page.md)", link_problems, "does not exist", id="link"),
    pytest.param("README.md", "![figure](docs/no_such_figure.png)", link_problems, "does not exist", id="image"),
    pytest.param("docs/cli.md", "[outside](../../shared/design/ARCHITECTURE.md)", link_problems,
                 "leaves the repository", id="link-outside"),
    pytest.param("docs/cli.md", "[anchor](plant.md#no-such-heading)", link_problems, "no heading with anchor",
                 id="anchor"),
    pytest.param("README.md", "`design/case.py`", reference_problems, "does not exist", id="stale-path"),
    pytest.param("docs/ros.md", "`controllers/cdr.py`", reference_problems, "does not exist", id="moved-file"),
    pytest.param("docs/ros.md", "`no_such_module.py`", reference_problems, "no such file", id="bare-file"),
    pytest.param("docs/design.md", "`interarea.design.retune`", reference_problems, "no module retune", id="module"),
    pytest.param("docs/design.md", "`interarea.design.linear.reduction.no_such_function`", reference_problems,
                 "defines no", id="attribute"),
    pytest.param("docs/cli.md", "`interarea design --no-such-option`", command_problems,
                 "has no option --no-such-option", id="option"),
    pytest.param("docs/cli.md", "`interarea simulate`", command_problems, "no command 'simulate'", id="command"),
    pytest.param("README.md", "`make deploy`", command_problems, "no make target deploy", id="make-target"),
    pytest.param("docs/cli.md", "| `--no-such-flag` | a row in the demo's table |", cli_reference_problems,
                 "demo has no option --no-such-flag", id="cli-reference"),
    pytest.param("README.md", "x" * README_MAX_BYTES, readme_problems, "more than 10240", id="readme-size"),
    pytest.param("docs/orphan.md", "a page nobody links", readme_problems, "does not link docs/orphan.md",
                 id="orphan-page"),
])
def test_a_broken_reference_is_caught(copy, page, text, check, expected):
    """The checks are live: one broken reference added to a copy is reported, and only it."""
    assert check(copy) == []
    doc = copy / page
    doc.write_text((doc.read_text() if doc.exists() else "# Orphan\n") + f"\n{text}\n")
    problems = check(copy)
    assert len(problems) == 1 and expected in problems[0], problems


def test_an_option_missing_from_the_reference_is_caught(copy):
    cli = copy / "docs" / "cli.md"
    text = cli.read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith("| `--skip-evaluate`"))
    cli.write_text(text.replace(row + "\n", ""))
    assert cli_reference_problems(copy) == ["docs/cli.md: interarea demo: option --skip-evaluate not listed"]
