"""A fingerprint of Python source that ignores comments, docstrings and layout.

The design's input hash covers the design package's code: a change of what
it computes must invalidate the committed design, a fixed comment or
docstring must not (it would cost a 2.5-minute regeneration and a commit
that changes nothing). The fingerprint is the module's token stream --
names, operators, literals -- without comments, blank lines and docstrings,
one token per line. Why tokens and not ``ast.dump``: the AST's node types and
fields change between Python versions, which would call the committed design
stale on another interpreter; the token stream is the same once 3.12's
f-string parts are joined back into one token (checked for 3.11-3.13 by
``tests/test_design_reuse.py``).
"""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

_SKIP = {tokenize.COMMENT, tokenize.NL, tokenize.ENCODING, tokenize.ENDMARKER}


def _docstring_starts(tree: ast.Module) -> set[tuple[int, int]]:
    """(line, column) of every docstring: the first statement of a module, class or function body."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                out.add((body[0].lineno, body[0].col_offset))
    return out


#: Python 3.12 splits an f-string into FSTRING_START ... FSTRING_END; 3.11 has one STRING token.
_FSTRING_START = getattr(tokenize, "FSTRING_START", None)
_FSTRING_END = getattr(tokenize, "FSTRING_END", None)


def _span(lines: list[str], start: tuple[int, int], end: tuple[int, int]) -> str:
    """The source text from ``start`` to ``end`` (tokenize's 1-based rows, 0-based columns)."""
    (r0, c0), (r1, c1) = start, end
    if r0 == r1:
        return lines[r0 - 1][c0:c1]
    return lines[r0 - 1][c0:] + "".join(lines[r0:r1 - 1]) + lines[r1 - 1][:c1]


def code_tokens(text: str) -> str:
    """The code of a module as text: one token per line, comments, blank lines and docstrings left out.

    Indentation tokens keep their kind, not their width; an f-string is one
    STRING token whatever the interpreter (3.12 tokenizes its parts).
    """
    docs = _docstring_starts(ast.parse(text))
    lines = text.splitlines(keepends=True)
    out = []
    depth, fstart, after_doc = 0, None, False
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if _FSTRING_START is not None and tok.type == _FSTRING_START:
            depth += 1
            fstart = tok.start if depth == 1 else fstart
            continue
        if depth:
            if tok.type == _FSTRING_END:
                depth -= 1
                if depth == 0:
                    out.append(f"STRING {_span(lines, fstart, tok.end)}")
            continue
        if tok.type == tokenize.STRING and tok.start in docs:
            after_doc = True          # ... and its NEWLINE
            continue
        if tok.type in _SKIP or (after_doc and tok.type == tokenize.NEWLINE):
            after_doc = False
            continue
        after_doc = False
        string = "" if tok.type in (tokenize.INDENT, tokenize.DEDENT) else tok.string
        out.append(f"{tokenize.tok_name[tok.type]} {string}")
    return "\n".join(out)


def code_fingerprint(path: Path) -> bytes:
    """:func:`code_tokens` of a source file, UTF-8."""
    return code_tokens(Path(path).read_text(encoding="utf-8")).encode()
