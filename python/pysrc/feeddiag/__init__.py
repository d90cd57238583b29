"""feeddiag: condition monitoring and diagnostics of ball-screw feed systems.

The engine is Rust (the Liu et al. 2023 3-DOF model of a ball-screw feed system with a
localized support-bearing defect, signature libraries, bearing diagnostics, library
matching); this package is a thin layer over it. Every call returns plain Python values:
the dicts have the keys and the numbers of the ``feeddiag`` command line's ``--json``
output (the engine builds both), samples are numpy float64 arrays. Heavy calls release the
GIL. A refused request raises :class:`feeddiag.Error` (a ``ValueError``) with the
engine's message.

>>> import feeddiag
>>> lib = feeddiag.SignatureLibrary.load("signatures/liu2023/library.jsonl")
>>> d = lib.diagnose(feeddiag.read_record("signatures/liu2023/examples/half-sine_4.3mm.mcap"))
>>> d["shape"], d["length_mm"]["estimate"]
"""

from ._feeddiag import (
    Error,
    InternalError,
    LibraryStream,
    Machine,
    Record,
    SignatureLibrary,
    __version__,
    build_library,
    diagnose_bearing,
    features,
    read_record,
    simulate,
)

__all__ = [
    "Error",
    "InternalError",
    "LibraryStream",
    "Machine",
    "Record",
    "SignatureLibrary",
    "__version__",
    "build_library",
    "diagnose_bearing",
    "features",
    "read_record",
    "simulate",
]
