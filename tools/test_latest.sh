#!/bin/sh
# make test-latest: the suite on the newest release of every dependency (not the lock), in
# .venv-latest; prints and writes out/test-latest.txt: the versions that differ from the lock and
# pytest's summary. Its exit code is pytest's, so a caller sees what broke; CI does not run it.
PYTHON=${1:-python3}; LOCK=${2:-tools/constraints.txt}; V=.venv-latest
mkdir -p out
rm -rf "$V" && "$PYTHON" -m venv "$V" || exit 1
"$V/bin/pip" install -q --upgrade pip && "$V/bin/pip" install -q --upgrade -e '.[test]' || exit 1
"$V/bin/pip" freeze --exclude-editable > out/latest-versions.txt
"$V/bin/python" -m pytest -q -n 2 --dist loadfile -m "not heavy" -p no:cacheprovider > out/latest-pytest.log 2>&1
code=$?
{
  echo "make test-latest: pytest exit $code"
  echo "versions that differ from $LOCK (lock -> newest):"
  "$V/bin/python" - "$LOCK" out/latest-versions.txt <<'PY'
import sys
def read(p):
    out = {}
    for line in open(p):
        line = line.strip()
        if line and not line.startswith("#") and "==" in line:
            k, v = line.split("==", 1)
            out[k.lower()] = v
    return out
lock, new = read(sys.argv[1]), read(sys.argv[2])
diff = [f"  {k}: {lock.get(k, '-')} -> {new.get(k, '-')}" for k in sorted(set(lock) | set(new))
        if lock.get(k) != new.get(k) and k not in ("pip", "setuptools")]
print("\n".join(diff) or "  none")
PY
  echo "pytest:"
  grep -E "^(FAILED|ERROR)" out/latest-pytest.log | head -40
  tail -n 1 out/latest-pytest.log
} | tee out/test-latest.txt
exit $code
