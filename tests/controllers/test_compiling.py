"""controllers.compiling: the collector's view is frozen inside, restored outside.

Freeze counts only go down inside a block (frozen objects that die leave the
permanent generation), so the tests check frozen (> 0) and thawed (== 0).
"""

from __future__ import annotations

import gc
import threading

import pytest

from controllers.compiling import compiling


@pytest.fixture(autouse=True)
def _thawed():
    gc.unfreeze()
    yield
    gc.unfreeze()


def test_compiling_freezes_and_thaws_reentrantly():
    with compiling():
        assert gc.get_freeze_count() > 0
        with compiling():
            assert gc.get_freeze_count() > 0
        assert gc.get_freeze_count() > 0  # the outer block still holds it
    assert gc.get_freeze_count() == 0


def test_compiling_thaws_after_the_last_thread_leaves():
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
    assert gc.get_freeze_count() == 0


def test_compiling_thaws_when_the_block_raises():
    with pytest.raises(RuntimeError, match="boom"), compiling():
        raise RuntimeError("boom")
    assert gc.get_freeze_count() == 0


def test_a_process_that_froze_itself_stays_frozen():
    gc.freeze()
    with compiling():
        pass
    assert gc.get_freeze_count() > 0  # not thawed by the block
