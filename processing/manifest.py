"""`manifest.json`: what each stage of a survey read, with which parameters, what it
wrote and how long it took (DESIGN.md). A stage whose inputs (by content hash) and
parameters are unchanged, and whose outputs are still there as written, is skipped;
anything else is redone. The manifest is rewritten atomically after each stage, so
a run killed at any point resumes from the last stage that finished.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from processing.atomic import write_text
from processing.errors import ProcessingError

VERSION = 1


def file_hash(path: Path) -> str:
    """sha256 of a file, or of a directory's files (names and contents, sorted)."""
    h = hashlib.sha256()
    path = Path(path)
    files = (
        sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    )
    for f in files:
        if path.is_dir():
            h.update(str(f.relative_to(path)).encode() + b"\0")
        with open(f, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


class Manifest:
    def __init__(self, path: Path):
        self.path = Path(path)
        self.data = {"version": VERSION, "stages": {}}
        if self.path.is_file():
            try:
                data = json.loads(self.path.read_text())
            except json.JSONDecodeError:
                raise ProcessingError(
                    f"{self.path}: not a manifest (corrupt JSON); remove it to start over"
                ) from None
            if data.get("version") == VERSION:
                self.data = data

    def _rel(self, p: Path) -> str:
        p = Path(p).resolve()
        try:
            return str(p.relative_to(self.path.parent.resolve()))
        except ValueError:
            return str(p)

    def _abs(self, s: str) -> Path:
        p = Path(s)
        return p if p.is_absolute() else self.path.parent / p

    def hashes(self, paths: dict[str, Path]) -> dict[str, str]:
        return {k: file_hash(p) for k, p in paths.items()}

    def is_current(self, stage: str, inputs: dict[str, str], params: dict) -> bool:
        """The stage ran with these input hashes and parameters and its outputs
        are unchanged since."""
        rec = self.data["stages"].get(stage)
        if (
            not rec
            or rec.get("inputs") != inputs
            or rec.get("params") != _plain(params)
        ):
            return False
        for rel, digest in rec.get("outputs", {}).items():
            p = self._abs(rel)
            if not p.exists() or file_hash(p) != digest:
                return False
        return True

    def record(
        self,
        stage: str,
        inputs: dict[str, str],
        params: dict,
        outputs: list[Path],
        timings_s: dict,
        result: dict | None = None,
    ) -> None:
        self.data["stages"][stage] = {
            "inputs": inputs,
            "params": _plain(params),
            "outputs": {self._rel(p): file_hash(p) for p in outputs},
            "timings_s": timings_s,
            "result": _plain(result or {}),
            "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        self.save()

    def result(self, stage: str) -> dict:
        return self.data["stages"].get(stage, {}).get("result", {})

    def forget(self, stage: str) -> None:
        if self.data["stages"].pop(stage, None) is not None:
            self.save()

    def save(self) -> None:
        write_text(self.path, json.dumps(self.data, indent=2) + "\n")


def _plain(obj):
    """JSON's own types (tuples to lists, paths to strings), for comparison."""
    return json.loads(json.dumps(obj, default=str))
