"""controllers.compiling: the collector's view is frozen inside, restored outside."""

from __future__ import annotations

import gc
import threading

from controllers.compiling import compiling


def test_compiling_freezes_and_thaws_reentrantly():
    before = gc.get_freeze_count()
    with compiling():
        inside = gc.get_freeze_count()
        with compiling():
            assert gc.get_freeze_count() >= inside
        assert gc.get_freeze_count() >= inside  # the outer block still holds it
    assert inside > 0
    assert gc.get_freeze_count() == before


def test_compiling_thaws_after_the_last_thread_leaves():
    before = gc.get_freeze_count()
    entered, release = threading.Event(), threading.Event()

    def hold():
        with compiling():
            entered.set()
            release.wait()

    t = threading.Thread(target=hold)
    t.start()
    entered.wait()
    with compiling():
        pass
    assert gc.get_freeze_count() > 0  # the other thread is still inside
    release.set()
    t.join()
    assert gc.get_freeze_count() == before


def test_compiling_thaws_when_the_block_raises():
    before = gc.get_freeze_count()
    try:
        with compiling():
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    assert gc.get_freeze_count() == before
