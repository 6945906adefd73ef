"""Sweeps: tasks x configurations x seeds, trained and evaluated as run folders, and one
summary (``tltlc sweep``, docs/scale.md).

- :mod:`tltlc.sweep.spec`: the sweep file (``format: tltlc.sweep``), checked;
- :mod:`tltlc.sweep.executors`: where the units of work run (local processes, Ray);
- :mod:`tltlc.sweep.driver`: the runs one after the other, reuse, resume, Ctrl-C;
- :mod:`tltlc.sweep.progress`: the progress of the whole sweep on stderr;
- :mod:`tltlc.sweep.summary`: ``summary.json`` and ``summary.md``.
"""

from __future__ import annotations
