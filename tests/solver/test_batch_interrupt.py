"""Ctrl-C during solve_batch (the GIL released, the work on other threads) raises
KeyboardInterrupt at once, not after the whole batch: the signal is sent to this process while a
batch that would take many seconds runs, and the call must end within 2 s of it."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import specpoly

posix = pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="POSIX signals")


@posix
def test_solve_batch_answers_ctrl_c():
    cases = np.load(os.path.join(os.path.dirname(__file__), "..", "data", "oracle_double.npz"))
    rows = np.flatnonzero(cases["chain"] == "TT")[:32]
    args = [cases[k][rows] for k in ("p", "n", "start", "end")]
    eta = cases["eta"][rows]
    c = time.perf_counter()
    specpoly.solve_batch("TT", *args, eta=eta, threads=1)
    per_row = (time.perf_counter() - c) / len(rows)
    # enough rows for ~60 s on one thread: far beyond the 2 s allowed after the signal
    reps = int(np.ceil(60.0 / (per_row * len(rows))))
    big = [np.concatenate([a] * reps) for a in args]
    big_eta = np.concatenate([eta] * reps)

    sent = []

    def interrupt():
        time.sleep(0.5)
        sent.append(time.perf_counter())
        signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)

    # Python's own handler, also where the suite was started with SIGINT ignored (a background job)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        t = threading.Thread(target=interrupt)
        t.start()
        with pytest.raises(KeyboardInterrupt):
            specpoly.solve_batch("TT", *big, eta=big_eta, threads=1)
        ended = time.perf_counter()
        t.join()
    finally:
        signal.signal(signal.SIGINT, old)
    assert sent and ended - sent[0] < 2.0, f"answered {ended - sent[0]:.2f} s after the signal"
