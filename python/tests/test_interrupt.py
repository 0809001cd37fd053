"""The GIL is released while the engine runs, and Ctrl-C (KeyboardInterrupt) stops it
promptly, leaving a resumable run directory."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pytest

import prsm
from conftest import BACKEND, GRID

#: Long enough that it is still running when the signal comes: 2000 instances (minutes).
LONG = """
name = "long"
scenario = "harmonic"
[model]
error_sd = 0.44e-6
[harmonic]
frequency = 200.0
measure_cycles = 4
[sweep]
draws = 1000
[sweep.axes]
clearance = [1e-5, 2e-5]
"""

#: How soon after the signal the call must return: the engine drops the batch in flight
#: within about a second (the runner's promise, which this checks: "promptly" is a time), and
#: the rest is slack for a loaded CI machine. The run itself would take minutes.
PROMPT_S = 5.0


def test_keyboard_interrupt_stops_promptly_and_can_resume(tmp_path):
    out = tmp_path / "long"
    sent = {}

    def interrupt() -> None:
        sent["at"] = time.monotonic()
        os.kill(os.getpid(), signal.SIGINT)

    # Python raises KeyboardInterrupt only with its own SIGINT handler installed, and it
    # installs none when started with SIGINT ignored (a shell's background job, `cmd &`): the
    # signal would then be lost, and the run would complete.
    handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.5, interrupt)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            prsm.run(LONG, backend=BACKEND, out=out, progress=False, threads=1)
    finally:
        signal.signal(signal.SIGINT, handler)
    took = time.monotonic() - sent["at"]
    assert took < PROMPT_S, f"returned {took:.2f} s after the signal"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["state"] != "complete"
    assert manifest["completed"] < 2000
    # The directory resumes: the run continues after its last finished batch, and the rows
    # it had are kept as they were. A resume first runs the cell's step check again (its
    # ladder is not stored), which takes the first batches: 4 leave room to commit more rows.
    before = (out / "instances.csv").read_bytes()
    resumed = prsm.run(LONG, backend=BACKEND, out=out, progress=False, resume=True, _max_batches=4)
    assert resumed.manifest["completed"] > manifest["completed"]
    assert (out / "instances.csv").read_bytes().startswith(before)


def test_python_threads_run_while_the_engine_works(tmp_path):
    # GRID with the automatic settling: seconds of engine time, long enough that a held GIL
    # would show as a stall of the thread far beyond its ticks.
    spec = tmp_path / "slow.toml"
    spec.write_text(GRID.replace("settle_cycles = 3\n", ""))
    ticks = []
    done = threading.Event()

    def count() -> None:
        while not done.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    try:
        start = time.monotonic()
        run = prsm.run(spec, backend=BACKEND, progress=False)
        end = time.monotonic()
    finally:
        done.set()
        t.join()
    engine_s = run.manifest["timings"]["simulate_s"]
    # A thread that sleeps 1 ms between ticks ticks about engine_s / 1 ms times; with the GIL
    # held while the engine works it could tick only before and after (a handful of times).
    during = [x for x in ticks if start < x < end]
    assert len(during) > 100 * engine_s, (len(during), engine_s)
    edges = [start] + during + [end]
    stall = max(b - a for a, b in zip(edges, edges[1:]))
    assert stall < 0.25 * engine_s, f"the thread stalled for {stall:.2f} s"
