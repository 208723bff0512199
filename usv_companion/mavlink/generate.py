"""Generate the project dialect's Python module from `usv.xml` with pymavlink's mavgen.

The XML includes common.xml; mavgen resolves includes beside the including file, so generation
runs in a scratch directory holding a copy of usv.xml and the included definitions shipped with
the installed pymavlink (dialects/v20). Run `python -m usv_companion.mavlink.generate` after
editing usv.xml and commit the result; tests/test_dialect.py checks that they agree.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
XML = HERE / "usv.xml"
MODULE = HERE / "usv.py"


def pymavlink_definitions() -> Path:
    """Directory of the MAVLink 2 XML definitions that ship with pymavlink."""
    import pymavlink
    return Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"


def _includes(xml: Path) -> list[str]:
    return re.findall(r"<include>\s*([^<\s]+)\s*</include>", xml.read_text())


def generate(xml: Path = XML, definitions: Path | None = None, validate: bool = True) -> str:
    """Source text of the Python module mavgen produces for `xml` (MAVLink 2, Python 3)."""
    from pymavlink.generator import mavgen, mavparse

    definitions = Path(definitions) if definitions else pymavlink_definitions()
    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        shutil.copyfile(xml, tmpdir / xml.name)
        pending, seen = list(_includes(xml)), set()
        while pending:
            name = pending.pop()
            if name in seen:
                continue
            seen.add(name)
            src = definitions / name
            if not src.exists():
                raise FileNotFoundError(f"{xml.name} includes {name}, not found in {definitions}")
            shutil.copyfile(src, tmpdir / name)
            pending.extend(_includes(src))
        out = tmpdir / xml.stem
        opts = mavgen.Opts(str(out), wire_protocol=mavparse.PROTOCOL_2_0, language="Python3",
                           validate=validate)
        cwd = os.getcwd()
        log = io.StringIO()
        try:
            os.chdir(tmpdir)          # mavgen records the file names as given: keep them bare
            with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
                ok = mavgen.mavgen(opts, [xml.name])
        finally:
            os.chdir(cwd)
        if not ok:
            raise RuntimeError(f"mavgen failed on {xml}:\n{log.getvalue()}")
        return (tmpdir / (xml.stem + ".py")).read_text()


def main() -> int:
    MODULE.write_text(generate())
    print(f"wrote {MODULE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
