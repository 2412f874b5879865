#!/usr/bin/env bash
# Builds the book (docs/, mdBook) into docs/book/ and checks it:
# - mdbook itself, installed with cargo when it is not on PATH (mdBook 0.5,
#   without its default features: no search index, no serve, no watch);
# - the build prints no warning and no error;
# - every link of the book and of README.md resolves (scripts/book_links.py);
# - no tracked file refers to anything outside the repository
#   (scripts/no_outside_refs.sh).
#
#   scripts/docs.sh                     # then open docs/book/index.html
set -euo pipefail
cd "$(dirname "$0")/.."

MDBOOK_VERSION=0.5.4
if ! mdbook --version 2>/dev/null | grep -q "^mdbook v0\.5\."; then
    echo "== cargo install mdbook $MDBOOK_VERSION"
    cargo install mdbook --locked --version "$MDBOOK_VERSION" --no-default-features
fi

echo "== mdbook build docs ($(mdbook --version))"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
rm -rf docs/book
mdbook build docs 2>&1 | tee "$log"
# mdBook reports broken markup, unknown settings and missing files as WARN
# or ERROR lines but may still exit 0: any of them fails the book.
if grep -E '(^|[^A-Za-z])(WARN|ERROR)([^A-Za-z]|$)' "$log" >/dev/null; then
    echo "docs: mdbook printed warnings or errors (above)" >&2
    exit 1
fi

echo "== links"
python3 scripts/book_links.py docs/book docs/src README.md

echo "== references outside the repository"
scripts/no_outside_refs.sh
