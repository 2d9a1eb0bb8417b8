"""The `fpm` command (docs/user-guide.md): the parser, the dispatch and the exit codes. Each subcommand is a
module tools/*_cmd.py (listed in tools/commands.py) with `add_parser(sub)` and `cmd_X(args) -> int`;
what they share is in tools/cli_helpers.py. `main(argv)` is callable from tests. Exit codes: 0 ok,
2 bad input, 3 diverged, 1 anything else."""
from __future__ import annotations

import argparse
import os
import signal
import sys

from tools import commands
from tools.backend import quiet_taichi
from tools.cli_helpers import InputError, validate_args

EXAMPLES = """examples:
  fpm run scenes/two_bar.yaml -o result.json
  fpm run scenes/hyperstatic_square.yaml --history h.csv --integrator verlet
  fpm render scenes/hyperstatic_lesson.yaml -o lesson.gif --frames-dir frames/
  fpm view scenes/pratt_bridge.yaml
  fpm force-method scenes/hyperstatic_square.yaml --redundant rod:CD --png stages.png
  fpm check scenes/pratt_bridge.yaml -o check.json --png modes.png
  fpm influence scenes/pratt_bridge.yaml --rod U1L2 --path L0,L1,L2,L3,L4 --png inf.png
  fpm exercise --random 3 --seed 7 -o ex/ && fpm exercise check ex/exercise.json answers.yaml
  fpm accuracy -o out/accuracy
  fpm bench -o out/bench
"""


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every `finally` cleans up (exit 143)."""


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line (no usage block), exit 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser():
    p = OneLineParser(prog="fpm", description="FPM Studio: the finite particle method "
                                "for teaching structural mechanics.", epilog=EXAMPLES,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    commands.add_parsers(sub)
    return p


def main(argv=None) -> int:
    quiet_taichi()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:         # a usage error (one line, exit 2) or --help (exit 0)
        return e.code if isinstance(e.code, int) else 2
    from engine.run.result import remove_temps
    from engine.model.scene import SceneError
    old_term = _catch_sigterm()
    try:
        validate_args(args)
        return args.func(args)
    except (SceneError, InputError) as e:
        print(f"fpm: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return _stop(130, "interrupted", argv)
    except Terminated:
        return _stop(143, "terminated", argv)
    except BrokenPipeError:
        return 1
    except Exception as e:  # one line, never a traceback (FPM_DEBUG=1 shows it)
        if os.environ.get("FPM_DEBUG"):
            raise
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"fpm: error: {type(e).__name__}: {msg}", file=sys.stderr)
        return 1
    finally:
        remove_temps()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def _stop(code, what, argv):
    """After Ctrl-C or SIGTERM: temp files removed, one line; from the console, leave at once
    (interpreter and Taichi teardown, or a worker still in LAPACK, would take seconds)."""
    from engine.run.result import remove_temps
    remove_temps()
    print(f"fpm: {what}", file=sys.stderr)
    if argv is None:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _catch_sigterm():
    """SIGTERM raises Terminated in the main thread (temp files are removed on the way out)."""
    def on_term(signum, frame):
        raise Terminated()
    try:
        return signal.signal(signal.SIGTERM, on_term)
    except ValueError:          # not the main thread (a test harness): leave it alone
        return None


if __name__ == "__main__":
    sys.exit(main())
