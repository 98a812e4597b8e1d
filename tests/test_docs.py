"""The README and the docs site: their tables match the code and their Python snippets run.

Every fenced ``python`` block of ``README.md`` and ``docs/**/*.md`` is executed, each in a fresh
namespace, one subprocess per page, with a temporary working directory (identical blocks, such
as a quickstart shown in the README and on its family's page, run once). Blocks that need a
trained manipulation checkpoint read ``KDPE_GYM_CHECKPOINT``, which points at the tiny
checkpoint of the wrapper tests (trained in seconds). Nothing is downloaded.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.manipulation.wrappers.conftest import tiny_checkpoint  # noqa: F401  (fixture)

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = [README, *sorted(DOCS.rglob("*.md"))]
FENCE = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)


def python_blocks(page: Path) -> list[tuple[int, str]]:
    """``(line, code)`` of each fenced python block of a page."""
    text = page.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start()) + 2, m.group(1)) for m in FENCE.finditer(text)]


def _first_pages() -> list[tuple[Path, list[tuple[int, str]]]]:
    """Each page with its blocks not already shown on an earlier page."""
    seen: set[str] = set()
    pages = []
    for page in PAGES:
        blocks = []
        for line, code in python_blocks(page):
            if code not in seen:
                seen.add(code)
                blocks.append((line, code))
        if blocks:
            pages.append((page, blocks))
    return pages


RUNNER = """
import sys, traceback
page = sys.argv[1]
blocks = {blocks!r}
for line, code in blocks:
    try:
        exec(compile(code, f"{{page}}:{{line}}", "exec"), {{"__name__": "__main__"}})
    except BaseException:
        traceback.print_exc()
        print(f"the python block at {{page}}:{{line}} failed", file=sys.stderr)
        sys.exit(1)
"""


@pytest.mark.slow
@pytest.mark.parametrize(
    "page, blocks",
    _first_pages(),
    ids=lambda value: str(value.relative_to(ROOT)) if isinstance(value, Path) else "",
)
def test_python_blocks_run(page, blocks, tiny_checkpoint, tmp_path):  # noqa: F811
    env = dict(os.environ)
    env.update(
        MUJOCO_GL=env.get("MUJOCO_GL", "egl"),
        HF_HUB_OFFLINE="1",
        OMP_NUM_THREADS="1",
        KDPE_GYM_CHECKPOINT=str(tiny_checkpoint),
        KDPE_GYM_RETRIEVAL_ROOT=str(tmp_path / "no_default_dataset"),
        PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")])),
    )
    script = RUNNER.format(blocks=blocks)
    result = subprocess.run(
        [sys.executable, "-c", script, str(page.relative_to(ROOT))],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-4000:]


def _table_after(text: str, first_row: str) -> str:
    """The Markdown table whose header row starts with ``first_row``."""
    start = text.index(first_row)
    lines = []
    for line in text[start:].splitlines():
        if not line.startswith("|"):
            break
        lines.append(line)
    return "\n".join(lines)


def methods_table_markdown() -> str:
    """The methods table of the README and the docs' home page, from the families' declarations."""
    import importlib

    from kdpe_gym.registry import FAMILY_DECLARATIONS

    # the package's own families only (a plug-in imported by another test adds its methods to
    # the global registry, not to the README)
    declared = [importlib.import_module(m).FAMILY for m in FAMILY_DECLARATIONS.values()]
    lines = ["| method | label | family | description |", "|---|---|---|---|"]
    for spec in (method for family in declared for method in family.methods):
        lines.append(f"| `{spec.name}` | {spec.label} | {spec.family} | {spec.description} |")
    return "\n".join(lines)


@pytest.mark.parametrize("page", [README, DOCS / "index.md"], ids=["README", "docs-index"])
def test_environment_table_is_the_registrys(page):
    from kdpe_gym.registry import env_table_markdown

    expected = env_table_markdown()
    text = page.read_text(encoding="utf-8")
    assert _table_after(text, expected.splitlines()[0]) == expected


@pytest.mark.parametrize("page", [README, DOCS / "index.md"], ids=["README", "docs-index"])
def test_methods_table_is_the_families_declarations(page):
    expected = methods_table_markdown()
    text = page.read_text(encoding="utf-8")
    assert _table_after(text, expected.splitlines()[0]) == expected


def test_readme_is_short_and_its_links_exist():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 300
    for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", text):
        assert (ROOT / target).exists(), f"README links to missing {target}"


def test_the_docs_speak_of_the_package_only():
    """No internal work periods, numbered issues or specification sections in README or docs."""
    pattern = re.compile("sess" + r"ion|issue [0-9]|SPEC " + "§", re.I)
    for page in PAGES:
        for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
            assert not pattern.search(line), f"{page.relative_to(ROOT)}:{number}: {line}"
