"""Every link to a docs page resolves: its file exists and so does its anchor (a heading's
GitHub slug or an explicit ``<a id>``), from the docs, the README, the code and the configs."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = page.read_text()
    prose = re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)  # a "# comment" in a code
    return (set(re.findall(r'<a id="([^"]+)"', text))          # block is no heading
            | {_slug(h) for h in re.findall(r"^#+ (.*)$", prose, re.M)})


def _broken(root: Path = ROOT) -> list[str]:
    docs = root / "docs"
    pages = {p.resolve(): _anchors(p) for p in [*docs.glob("*.md"), root / "README.md"]}
    bad = []

    def check(where: Path, target: Path, frag: str | None, shown: str) -> None:
        target = target.resolve()
        if not target.exists():
            bad.append(f"{where.relative_to(root)}: {shown} (no such file)")
        elif frag and target in pages and frag not in pages[target]:
            bad.append(f"{where.relative_to(root)}: {shown} (no such anchor)")

    for page in [*docs.glob("*.md"), root / "README.md"]:  # markdown links, relative
        for m in re.finditer(r"\]\(([^)\s#]*)(?:#([^)\s]+))?\)", page.read_text()):
            path, frag = m.group(1), m.group(2)
            if re.match(r"[a-z]+:", path):
                continue
            check(page, page.parent / path if path else page, frag, f"link {m.group(0)[1:]}")
    sources = [*root.glob("rcmac/**/*.py"), *root.glob("conf/**/*.yaml"),
               *root.glob("rcmac/**/*.yaml"), *root.glob("bench/*.py"), *docs.glob("*.md"),
               root / "README.md", root / "Makefile"]
    for f in [f for f in sources if f.exists()]:  # references in code: docs/page.md#anchor
        for m in re.finditer(r"docs/([\w\-]+\.md)(?:#([\w\-]+))?", f.read_text()):
            check(f, docs / m.group(1), m.group(2), m.group(0))
    return bad


def test_every_link_to_a_docs_page_resolves():
    bad = _broken()
    assert not bad, "broken links:\n" + "\n".join(bad)


def test_the_checker_finds_a_missing_anchor_and_a_missing_page(tmp_path):
    assert _slug("The paper's settings: 5 minutes per run") == "the-papers-settings-5-minutes-per-run"
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "game.md").write_text('# The game\n\n<a id="capture"></a>\n\n## Two words\n'
                                               '```bash\n# a comment, no heading\n```\n')
    assert _anchors(tmp_path / "docs" / "game.md") == {"the-game", "capture", "two-words"}
    (tmp_path / "README.md").write_text("[ok](docs/game.md#capture) [ok](docs/game.md#two-words)\n"
                                        "[bad](docs/game.md#captured) [gone](docs/rules.md)\n")
    (tmp_path / "rcmac").mkdir()
    (tmp_path / "rcmac" / "env.py").write_text("# docs/game.md#the-game, docs/game.md#nope\n")
    assert sorted(_broken(tmp_path)) == [
        "README.md: docs/game.md#captured (no such anchor)",
        "README.md: docs/rules.md (no such file)",
        "README.md: link (docs/game.md#captured) (no such anchor)",
        "README.md: link (docs/rules.md) (no such file)",
        "rcmac/env.py: docs/game.md#nope (no such anchor)"]
