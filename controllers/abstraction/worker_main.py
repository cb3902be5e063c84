"""A local synthesis worker: ``python -m controllers.abstraction.worker_main``.

:class:`~controllers.abstraction.workers.LocalPool` starts one per core. It reads
requests from its standard input and writes answers to its standard output, each a
frame of an 8-byte little-endian length and that many bytes of pickle:

* request ``(job_id, posts, target, avoid)``: a local reach-avoid problem;
* answer ``(job_id, True, ReachAvoidResult)`` or ``(job_id, False, (type name, message))``;
* request ``("compile", names)``: compile the named synthesis kernels (its share of
  the pool's first compilation, written to numba's disk cache), answered
  ``("compile", True, None)`` (or ``False`` and the error, as above).

The worker solves one problem at a time with one thread (the pool sets the thread
limits in its environment) and exits at the end of its input, which is also what
happens when the process that started it dies: a worker never outlives its pool.
Anything the solver prints goes to standard error, never into the answers. Both ends
are this package's own processes, so the frames are trusted pickles.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import struct
import sys
from typing import IO, Any

HEADER = struct.Struct("<Q")


def read_frame(stream: IO[bytes]) -> bytes | None:
    """One frame's payload from ``stream``, or None at the end of the stream."""
    head = stream.read(HEADER.size)
    if len(head) < HEADER.size:
        return None
    (n,) = HEADER.unpack(head)
    data = stream.read(n)
    if len(data) < n:
        return None
    return data


def write_frame(stream: IO[bytes], obj: Any) -> None:
    """Pickle ``obj`` into one frame on ``stream`` and flush it."""
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(HEADER.pack(len(data)))
    stream.write(data)
    stream.flush()


def serve(requests: IO[bytes], answers: IO[bytes]) -> None:
    """Answer requests until the end of ``requests``."""
    from controllers.abstraction.synthesis import solve_reach_avoid
    from controllers.abstraction.synthesis_kernels import compile_kernels

    while True:
        data = read_frame(requests)
        if data is None:
            return
        request = pickle.loads(data)
        job_id = request[0]
        try:
            if job_id == "compile":
                compile_kernels(tuple(request[1]))
                answer = (job_id, True, None)
            else:
                answer = (job_id, True, solve_reach_avoid(*request[1:]))
        except Exception as err:  # reported to the pool, which raises it in the planner
            answer = (job_id, False, (type(err).__name__, str(err)))
        write_frame(answers, answer)


def main() -> None:
    """Serve on the process's standard streams (answers on a private copy of stdout)."""
    answers = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # stray prints go to stderr
    with contextlib.suppress(BrokenPipeError, KeyboardInterrupt):  # the pool went away
        serve(sys.stdin.buffer, answers)


if __name__ == "__main__":
    main()
