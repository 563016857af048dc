"""motorik.runtime.io.ring: The tick's records to the I/O process: the shared-memory ring, the record codec, what crosses (handoff), the tick's side (writer) and the I/O process (writer_main)."""
