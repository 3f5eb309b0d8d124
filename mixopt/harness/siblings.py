"""Layer 7: a run a study lacks, taken from a sibling study folder that computed it the same way.

A study folder (:class:`mixopt.harness.runner.Study`) is named after the study's settings.
Another folder under the same root is a *sibling* that may supply a run when its settings
differ from the study's only in the study's ``composition`` keys (the settings that say which
runs a study holds, not how one is computed: its method list, its runs per method), and its
run file is a finished run of the same task (method, run, seed, budget, options, problem)
with the code version the study has for that method
(:func:`~mixopt.harness.code_versions.method_version`).

A folder of the runner before per-method versions was named after the settings and the whole
code version (``settings.json`` holds it as ``code``) and its run files carry no version of
their own: its runs are taken while that whole version is today's
(:func:`~mixopt.harness.code_versions.study_code_version`), and stamped with their method's.
Such a folder with the very same settings is a sibling of every study, ``composition`` or not,
so a runner update alone does not discard finished runs.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from .code_versions import study_code_version
from .records import CODE_VERSION, ok, record_error


class Siblings:
    """The sibling folders of the study folder ``folder`` with ``settings``; ``version(method)``
    is the study's code version of a method. The folders are listed once per object."""

    def __init__(self, folder: Path, settings: dict, composition: frozenset[str], version: Callable[[str], str]):
        self.folder, self.settings, self.composition, self.version = folder, settings, composition, version
        self._folders: list[tuple[Path, str | None]] | None = None
        self._whole: str | None = None

    def same_runs(self, settings: dict) -> bool:
        """Whether ``settings`` compute every run as the study's do (they differ in ``composition`` only)."""
        def strip(d: dict) -> str:
            return json.dumps({k: v for k, v in d.items() if k not in self.composition}, sort_keys=True, default=str)

        return strip(settings) == strip(self.settings)

    def folders(self) -> list[tuple[Path, str | None]]:
        """``(folder, whole code version it is named after, or None)`` of every sibling."""
        if self._folders is None:
            self._folders = []
            parent = self.folder.parent
            for d in sorted(parent.iterdir()) if parent.is_dir() else ():
                try:
                    meta = json.loads((d / "settings.json").read_text(encoding="utf-8"))
                    if d != self.folder and self.same_runs(meta["settings"]):
                        self._folders.append((d, meta.get("code")))
                except (OSError, ValueError, KeyError, TypeError, AttributeError):
                    continue  # no settings, damaged: not a donor
        return self._folders

    def supply(self, task: Mapping[str, Any], name: str) -> bytes | None:
        """The bytes of a sibling's finished run file ``<name>.json`` of ``task`` (a task as a
        dict) with the study's version of its method; None if no sibling has one."""
        want = json.loads(json.dumps(dict(task), default=str))
        mine = self.version(task["method"])
        for d, whole in self.folders():
            f = d / f"{name}.json"
            try:
                data = f.read_bytes() if f.is_file() else None
                rec = json.loads(data.decode("utf-8")) if data is not None else None
            except (OSError, ValueError):
                continue  # unreadable, damaged: not a donor
            if data is None or not isinstance(rec, dict) or rec.get("task") != want or record_error(rec) is not None \
                    or not ok(rec):
                continue
            if CODE_VERSION not in rec:  # a folder named after the whole code version
                if whole is None or whole != self._whole_version():
                    continue
                return json.dumps({**rec, CODE_VERSION: mine}).encode()
            if rec[CODE_VERSION] == mine:
                return data
        return None

    def _whole_version(self) -> str:
        if self._whole is None:
            self._whole = study_code_version()
        return self._whole


__all__ = ["Siblings"]
