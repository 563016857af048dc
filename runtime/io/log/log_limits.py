"""Hard limits on what reading one MCAP file may cost (``log info``, ``log recover``, ``replay``, ``--resim``).

A log is input like any other: a file of a few kilobytes can declare a chunk of gigabytes, hold
a zstd frame that inflates 30 000-fold, claim a record of 2**63 bytes, or be a sparse file of
10 GB that occupies no disk. Every reading path of `mcap_scan.LogScan` checks these limits
before it allocates or decompresses, and a file over one is reported as damage that names the
limit (``limit runtime.io.log.log_limits.MAX_CHUNK_BYTES = 16777216``), at its byte offset. With
them, the work of reading a file is linear in its size and its memory bounded by a chunk:
the worst a file of S bytes can hold is (16 S + 1 MiB) / 31 B empty messages (34 000 for a
small file, 0.5 per byte of a large one; each a Python object when read).

==================  =========  =================================================================
limit               value      what it bounds
==================  =========  =================================================================
MAX_RECORD_BYTES    64 MiB     one record's body on disk (a chunk's compressed bytes, an attachment)
MAX_CHUNK_BYTES     16 MiB     one chunk's declared, and actual, uncompressed size
MAX_EXPANSION       16         all chunks of a file decompress to at most
                               MAX_EXPANSION x its size + EXPANSION_FLOOR
EXPANSION_FLOOR     1 MiB      (what a small file may inflate to whatever its size)
RESYNC_BYTES        256 MiB    bytes of candidate records checked (read, decompressed, CRC'd)
                               while looking for the next valid record after damage
==================  =========  =================================================================

The values are far above what a real log needs: motorik closes a chunk every 50 ms (about
30 KiB uncompressed at 1 kHz), the mcap writer's default chunk is 1 MiB, and a motorik log
decompresses to 3.4 times its size (``runs/reach.mcap``: 1.23 MB of chunks, 4.2 MB
uncompressed), a fifth of MAX_EXPANSION.
"""
from __future__ import annotations

__all__ = ["MAX_RECORD_BYTES", "MAX_CHUNK_BYTES", "MAX_EXPANSION", "EXPANSION_FLOOR", "RESYNC_BYTES", "named"]

MAX_RECORD_BYTES = 64 << 20
MAX_CHUNK_BYTES = 16 << 20
MAX_EXPANSION = 16
EXPANSION_FLOOR = 1 << 20
RESYNC_BYTES = 256 << 20


def named(name: str) -> str:
    """``"limit runtime.io.log.log_limits.NAME = value"``: how a message names the limit it hit."""
    return f"limit runtime.io.log.log_limits.{name} = {globals()[name]}"
