#!/usr/bin/env bash
# Fails when a tracked file (outside .ci/, which belongs to the CI machinery)
# refers to something a reader of the repository cannot open: the design or
# paper notes kept beside the repository, the folder they live in, a path on
# the development machine, or a number in the project's issue tracker. The
# repository says things in its own words: the conventions are in
# docs/src/conventions.md, the corrections to the paper in
# docs/src/paper-corrections.md.
#
# Issue numbers are caught as the word "issue" (or "issues", "PR") followed
# by a number, with or without '#', and as a '#' and 1-4 digits standing on
# their own. Not flagged: '#' after a letter, digit, '&', '#', '/', ':', a
# quote or a backtick, or after ': ' (candump frames 123#0102, upstream
# references owner/repo#N, HTML entities &#39;, CSS colours "color: #222",
# strings such as "#1", Rust attributes #[derive], raw strings r#"..."#).
#
#   scripts/no_outside_refs.sh          # exit 1 and the offending lines if any
set -euo pipefail
cd "$(dirname "$0")/.."

# The names are split so that this script does not match itself.
design='DESIGN''\.md'
paper='PAPER''\.md'
shared='\.\./''shared'
machine='/work''/'
names="$design|$paper|$shared|$machine"
issue_word='\b([Ii]ssues?|PRs?|[Pp]ull requests?) ?#?[0-9]+'
lone_hash='(?<![\w&#/:"'"'"'`\\])(?<!: )#[0-9]{1,4}\b'

status=0
report() {
    local what=$1 out=$2
    if [ -n "$out" ]; then
        echo "== tracked files that mention $what:"
        echo "$out"
        status=1
    fi
}
# -I: skip binary files. git grep exits 1 when nothing matches.
report "files outside the repository" \
    "$(git grep -I -n -E "$names" -- . ':(exclude).ci' || true)"
report "issue numbers" \
    "$(git grep -I -n -P "$issue_word|$lone_hash" -- . ':(exclude).ci' || true)"

if [ "$status" -eq 0 ]; then
    echo "no outside references: $(git ls-files -- . ':(exclude).ci' | wc -l) tracked files checked"
fi
exit "$status"
