#!/usr/bin/env python3
"""Checks the links of the built book and of README.md (standard library only).

    scripts/book_links.py docs/book docs/src README.md

- Every chapter in docs/src has its page in the built book (a chapter left
  out of SUMMARY.md is not built).
- Every relative link in a built page points to a file of the book and,
  with a fragment, to an id in that page. A link out of docs/src (to a file
  of the repository) does not survive the build and is reported too.
- Every relative link in README.md points to a file of the repository and,
  for a chapter with a fragment, to one of its headings.

Exits 1 and lists the broken links, if any.
"""

import re
import sys
from html.parser import HTMLParser
from pathlib import Path

SKIP_PAGES = {"print.html", "toc.html", "404.html"}
EXTERNAL = re.compile(r"^([a-z][a-z0-9+.-]*:|//)", re.I)


class Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids = set()
        self.hrefs = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        if tag == "a" and a.get("name"):
            self.ids.add(a["name"])
        if tag == "a" and a.get("href") is not None:
            self.hrefs.append(a["href"])


def parse(path):
    p = Page()
    p.feed(path.read_text(encoding="utf-8"))
    return p


def heading_id(text):
    """mdBook's id of a heading: lower case, alphanumerics, '-' and '_' kept,
    whitespace to '-', everything else dropped."""
    text = re.sub(r"[`*_]{1,2}(?=\S)|(?<=\S)[`*_]{1,2}", "", text)  # emphasis, code
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # links
    out = []
    for ch in text.strip().lower():
        if ch.isalnum() or ch in "-_":
            out.append(ch)
        elif ch.isspace():
            out.append("-")
    return "".join(out) or "section"


def markdown_ids(path):
    ids, seen, fence = set(), {}, False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
        if fence:
            continue
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            base = heading_id(m.group(1))
            n = seen.get(base, 0)
            ids.add(base if n == 0 else f"{base}-{n}")
            seen[base] = n + 1
    return ids


def check_book(book, src, errors):
    for chapter in sorted(src.rglob("*.md")):
        rel = chapter.relative_to(src)
        if rel.name == "SUMMARY.md":
            continue
        if not (book / rel.with_suffix(".html")).is_file():
            errors.append(f"{chapter}: not built (is it in SUMMARY.md?)")
    pages = {}
    for html in sorted(book.rglob("*.html")):
        if html.name in SKIP_PAGES:
            continue
        pages[html.resolve()] = parse(html)
    root = book.resolve()
    for path, page in pages.items():
        for href in page.hrefs:
            if not href or EXTERNAL.match(href):
                continue
            target, _, frag = href.partition("#")
            dest = (path.parent / target).resolve() if target else path
            name = path.relative_to(root)
            if root not in dest.parents and dest != root:
                errors.append(f"{name}: {href}: leaves the book")
                continue
            if dest.is_dir():
                dest = dest / "index.html"
            if not dest.exists():
                errors.append(f"{name}: {href}: no such page")
                continue
            if frag and dest.suffix == ".html":
                ids = pages[dest].ids if dest in pages else parse(dest).ids
                if frag not in ids:
                    errors.append(f"{name}: {href}: no such anchor")


def check_markdown(md, errors):
    text = md.read_text(encoding="utf-8")
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    for m in re.finditer(r"\]\(([^)\s]+)\)", text):
        href = m.group(1)
        if EXTERNAL.match(href):
            continue
        target, _, frag = href.partition("#")
        dest = (md.parent / target) if target else md
        if not dest.exists():
            errors.append(f"{md}: {href}: no such file")
        elif frag and dest.suffix == ".md" and frag not in markdown_ids(dest):
            errors.append(f"{md}: {href}: no such heading")


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    book, src = Path(sys.argv[1]), Path(sys.argv[2])
    errors = []
    check_book(book, src, errors)
    for md in sys.argv[3:]:
        check_markdown(Path(md), errors)
    for e in errors:
        print(e)
    if errors:
        print(f"{len(errors)} broken link(s)")
        sys.exit(1)
    print("links: every link of the book and of " + ", ".join(sys.argv[3:]) + " resolves")


if __name__ == "__main__":
    main()
