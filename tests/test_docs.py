"""The documentation runs: every ```python block of the README and of each page under docs/.

Each page's python blocks run in order, in one fresh interpreter started from the repository
root (so ``generated.<robot>`` imports the committed modules), sharing one namespace as a
reader pasting them one after another would. A python block followed directly by a block
fenced ```` ```text title="Output" ```` shows what it prints: the test compares that block
with the block's standard output exactly (trailing spaces aside). Blocks that must not run
(shell commands, robot files, output of commands) are fenced as something else: console,
bash, toml, text.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
# Pages whose blocks take long run with -m exhaustive: optimization.md's minimum-effort motion
# derives the Puma 560 with its dynamics in-process (about 45 s).
SLOW_PAGES = {"optimization.md"}
OUTPUT_INFO = 'text title="Output"'
FENCE = re.compile(r"^(?P<indent> *)(?P<fence>```+|~~~+)(?P<info>[^\n`]*)$")
MARKER = "\x00derive-docs-block\x00"


@dataclass(frozen=True)
class Block:
    """One fenced block: its info string (``python``, ``text title="Output"``, ...), its
    first line's number in the page (1-based) and its text."""

    info: str
    line: int
    text: str


def fenced_blocks(text: str) -> list[Block]:
    """Every fenced block of a Markdown text, in order (fences may be indented)."""
    blocks, lines, index = [], text.splitlines(), 0
    while index < len(lines):
        opening = FENCE.match(lines[index])
        if not opening:
            index += 1
            continue
        indent, fence = len(opening["indent"]), opening["fence"]
        body, end = [], index + 1
        while end < len(lines) and lines[end].strip() != fence:
            body.append(lines[end][indent:] if lines[end][:indent].strip() == "" else lines[end])
            end += 1
        text_of_body = "".join(f"{line}\n" for line in body)
        blocks.append(Block(opening["info"].strip(), index + 2, text_of_body))
        index = end + 1
    return blocks


def examples(page: Path) -> list[tuple[Block, Block | None]]:
    """The page's python blocks, each with the output block that follows it (or None)."""
    text = page.read_text()
    blocks = fenced_blocks(text)
    lines = text.splitlines()
    found = []
    for position, block in enumerate(blocks):
        if block.info != "python":
            continue
        output = None
        if position + 1 < len(blocks) and blocks[position + 1].info == OUTPUT_INFO:
            after = blocks[position + 1]
            end_of_code = block.line + block.text.count("\n")  # the closing fence's line
            between = lines[end_of_code:after.line - 2]
            if all(not line.strip() for line in between):
                output = after
        found.append((block, output))
    return found


RUNNER = """
import json, sys
blocks = json.loads(sys.stdin.read())
namespace = {"__name__": "__main__"}
for name, code in blocks:
    sys.stdout.write(MARKER)
    sys.stdout.flush()
    exec(compile(code, name, "exec"), namespace)
    sys.stdout.flush()
""".replace("MARKER", repr(MARKER))


def run_page(page: Path, cache: Path) -> tuple[list[tuple[Block, Block | None]], list[str]]:
    """Run the page's python blocks; the standard output of each, in order."""
    found = examples(page)
    relative = page.relative_to(REPO)
    payload = json.dumps([(f"{relative}:{block.line}", block.text) for block, _ in found])
    env = {**os.environ, "MPLBACKEND": "Agg", "DERIVE_CACHE_DIR": str(cache),
           "PYTHONPATH": str(REPO)}
    result = subprocess.run([sys.executable, "-c", RUNNER], input=payload, cwd=REPO, env=env,
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, (
        f"{relative}: a python block failed\n--- stdout\n{result.stdout[-4000:]}\n"
        f"--- stderr\n{result.stderr[-6000:]}")
    outputs = result.stdout.split(MARKER)[1:]
    assert len(outputs) == len(found)
    return found, outputs


def _normalised(text: str) -> str:
    return "\n".join(line.rstrip() for line in text.strip("\n").splitlines())


def test_fenced_blocks_and_outputs_are_read():
    text = ('x\n```python\nprint(1)\n```\n\n```text title="Output"\n1\n```\n'
            '  ```python\n  a = 2\n  ```\n```console\n$ derive list\n```\n')
    blocks = fenced_blocks(text)
    assert [block.info for block in blocks] == ["python", OUTPUT_INFO, "python", "console"]
    assert blocks[2].text == "a = 2\n" and blocks[0].line == 3


def test_every_page_has_a_test():
    assert (REPO / "docs" / "index.md") in PAGES and len(PAGES) > 10
    assert SLOW_PAGES <= {page.name for page in PAGES}


@pytest.fixture(scope="module")
def docs_cache(tmp_path_factory) -> Path:
    """One compiled cache for the pages (a library built by one page is loaded by the next)."""
    return tmp_path_factory.mktemp("docs-cache")


@pytest.mark.parametrize(
    "page",
    [pytest.param(page, id=str(page.relative_to(REPO)),
                  marks=[pytest.mark.exhaustive] if page.name in SLOW_PAGES else [])
     for page in PAGES])
def test_page_examples_run_and_print_what_is_shown(page, docs_cache):
    found, outputs = run_page(page, docs_cache)
    for (block, shown), printed in zip(found, outputs, strict=True):
        if shown is not None:
            assert _normalised(printed) == _normalised(shown.text), (
                f"{page.relative_to(REPO)}:{block.line}: the block prints\n{printed}\n"
                f"but the page shows (line {shown.line})\n{shown.text}")


def update(page: Path, cache: Path) -> None:
    """Rewrite the page's Output blocks with what their python blocks print."""
    found, outputs = run_page(page, cache)
    lines = page.read_text().splitlines(keepends=True)
    for (_, shown), printed in reversed(list(zip(found, outputs, strict=True))):
        if shown is None:
            continue
        start = shown.line - 1
        end = start + shown.text.count("\n")
        indent = re.match(r" *", lines[start - 1])[0]
        body = [f"{indent}{line}\n" if line else "\n" for line in _normalised(printed).split("\n")]
        lines[start:end] = body
    page.write_text("".join(lines))


if __name__ == "__main__":
    # python tests/test_docs.py PAGE ...: rewrite those pages' Output blocks from a fresh run.
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        for argument in sys.argv[1:]:
            update(Path(argument).resolve(), Path(folder))
