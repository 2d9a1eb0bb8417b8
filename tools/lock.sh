#!/bin/sh
# make lock: resolve the project's dependencies afresh and write them, exactly, to the lock
# (tools/constraints.txt). Run make test on the result before committing it.
PYTHON=${1:-python3}; LOCK=${2:-tools/constraints.txt}; V=.venv-lock
rm -rf "$V" && "$PYTHON" -m venv "$V" || exit 1
"$V/bin/pip" install -q --upgrade pip setuptools && "$V/bin/pip" install -q '.[test]' || exit 1
{
  sed -n '1,/^[^#]/p' "$LOCK" | grep '^#'
  "$V/bin/pip" freeze --all | grep -v -i -E '^(fpm-studio|wheel)[= @]'
} > "$LOCK.new" && mv "$LOCK.new" "$LOCK"
rm -rf "$V"
echo "wrote $LOCK: $(grep -vc '^#' "$LOCK") pinned packages"
