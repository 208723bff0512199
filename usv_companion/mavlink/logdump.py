"""`usv-companion logdump LOG [mavlogdump options]`: pymavlink's mavlogdump with the project dialect.

`mavlogdump.py --dialect NAME` loads the module `pymavlink.dialects.v20.NAME` (and, when that is
missing, tries to generate it from XML inside pymavlink's own directory), so it cannot find the
project's dialect and prints our messages as UNKNOWN_44000. This runs the same mavlogdump - every
option, the same output - with `usv_companion.mavlink.usv` registered under the name `usv` in
this process only; nothing is written anywhere. The dialect is common.xml plus the USV_*
messages: ArduPilot-only messages in a log from a real autopilot print as UNKNOWN_<id> here.

    usv-companion logdump run.tlog --types USV_ELLIPSE_OBSTACLE,HEARTBEAT
    python -m usv_companion.mavlink.logdump run.tlog --format json
"""

from __future__ import annotations

import runpy
import sys

DIALECT_NAME = "usv"


def register_dialect() -> None:
    """Make `mavutil.set_dialect("usv")` (and so mavlogdump's --dialect usv) find our module."""
    import pymavlink.dialects.v20 as v20

    from . import dialect
    sys.modules[f"pymavlink.dialects.v20.{DIALECT_NAME}"] = dialect
    setattr(v20, DIALECT_NAME, dialect)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    register_dialect()
    if not any(a == "--dialect" or a.startswith("--dialect=") for a in args):
        args = ["--dialect", DIALECT_NAME, *args]
    saved = sys.argv
    sys.argv = ["mavlogdump.py", *args]
    try:
        runpy.run_module("pymavlink.tools.mavlogdump", run_name="__main__", alter_sys=True)
    except SystemExit as exc:                    # mavlogdump (and argparse) exit this way
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    finally:
        sys.argv = saved
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
