"""MkDocs hook: the command-line reference and the API pages, generated when the site is built.

- ``reference/cli.md``: its ``<!-- pincal-cli-reference -->`` marker becomes
  ``pincal --help`` and ``pincal COMMAND --help`` for every command, taken
  from the parsers themselves (:func:`cli_reference`), so the page cannot
  drift from ``--help``. tests/test_docs.py checks it against the command's
  own output.
- ``reference/api/index.md``: ``<!-- pincal-api-exports -->`` becomes the
  table of ``pincal``'s top-level names.
- ``reference/api/STAGE.md``: its ``<!-- pincal-api: STAGE -->`` marker
  becomes one mkdocstrings block per module of ``src/pincal/STAGE/``, so a
  module added to a stage is documented without editing the page; the
  docstrings' Sphinx roles (``:func:``, ``:mod:``...) are left out of the HTML.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

#: Help is formatted at this width, here and in the test that compares it with ``pincal COMMAND --help``.
WIDTH = 100
PACKAGE = Path(__file__).resolve().parents[2] / "src" / "pincal"
_CLI_MARKER = "<!-- pincal-cli-reference -->"
_EXPORTS_MARKER = "<!-- pincal-api-exports -->"
_API_MARKER = re.compile(r"<!-- pincal-api: (\w+) -->")
#: Sphinx roles in the docstrings (``:func:`calibrate```), which mkdocstrings prints as they are written.
_ROLE = re.compile(r":(?:py:)?(?:func|mod|class|meth|attr|data|exc|obj):(?=<code>)")


def commands() -> dict[str, argparse.ArgumentParser]:
    """The top-level parser (key ``""``) and every command's parser, in the order ``pincal --help`` lists them."""
    from pincal.cli.main import _parser

    parser = _parser()
    found = {"": parser}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            found.update(action.choices)
    return found


def help_text(parser: argparse.ArgumentParser) -> str:
    """``parser.format_help()`` at :data:`WIDTH` columns (argparse reads the width from $COLUMNS)."""
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH)
    try:
        return parser.format_help()
    finally:
        if saved is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = saved


def cli_reference() -> str:
    """The reference as Markdown: a section per command, its summary and its ``--help`` verbatim."""
    parsers = commands()
    summaries = {}
    for action in parsers[""]._actions:
        if isinstance(action, argparse._SubParsersAction):
            summaries = {choice.dest: choice.help for choice in action._choices_actions}
    lines = ["## pincal", "", "```text", help_text(parsers[""]).rstrip("\n"), "```", ""]
    for name, parser in parsers.items():
        if not name:
            continue
        lines += [f"## pincal {name}", "", _sentence(summaries.get(name) or ''), "",
                  "```text", help_text(parser).rstrip("\n"), "```", ""]
    return "\n".join(lines)


def api_blocks(stage: str) -> str:
    """One mkdocstrings block per module of ``pincal.STAGE`` (its ``__init__`` first)."""
    folder = PACKAGE / stage
    if not folder.is_dir():
        raise ValueError(f"no stage folder {folder}")
    modules = [f"pincal.{stage}"] + [f"pincal.{stage}.{p.stem}" for p in sorted(folder.glob("*.py"))
                                     if p.stem != "__init__"]
    return "\n\n".join(f"::: {module}" for module in modules)


def exports_table() -> str:
    """Rows of ``pincal``'s top-level names and the module that defines each."""
    from pincal import _EXPORTS

    return "\n".join(f"| `pincal.{name}` | `{module}` |" for name, module in sorted(_EXPORTS.items()))


def on_page_markdown(markdown: str, page, config, files) -> str:  # MkDocs hook
    if _CLI_MARKER in markdown:
        markdown = markdown.replace(_CLI_MARKER, cli_reference())
    markdown = markdown.replace(_EXPORTS_MARKER, exports_table())
    return _API_MARKER.sub(lambda match: api_blocks(match[1]), markdown)


def on_page_content(html: str, page, config, files) -> str:  # MkDocs hook
    """The docstrings' Sphinx roles left out: ``:func:`x``` reads as ``x``."""
    return _ROLE.sub("", html)


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:] + "." if text else ""
