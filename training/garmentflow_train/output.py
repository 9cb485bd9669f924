"""The output folder of a command that writes many files: refused if it already holds some,
so that a new run's files never mix with an old run's (a stale frame beyond the new count, a
model beside another's sidecar)."""

import shutil
from pathlib import Path


def claim_output(out: Path, force: bool, owned: tuple[str, ...] = ()) -> None:
    """Make `out` a folder to write into. A file, or a folder with anything in it, is refused
    (exit 1, naming it) unless `force`; then only `owned` (paths inside `out` that this command
    writes, e.g. `TS/depth`) are removed first, never the folder itself or anything else in it,
    so that a mistyped `--out` cannot delete more than a rerun would replace."""
    if out.exists() and not out.is_dir():
        raise SystemExit(f"error: {out}: is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise SystemExit(f"error: {out}: already holds files: pass --force to replace this command's "
                             "own outputs in it, or choose another folder")
        for name in owned:
            path = out / name
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            elif path.exists() or path.is_symlink():
                path.unlink()
    out.mkdir(parents=True, exist_ok=True)
