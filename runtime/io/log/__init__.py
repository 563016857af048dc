"""motorik.runtime.io.log: The disk: the MCAP log, its bounded scan and limits, run metadata, storage faults, recover, replay, demonstrations from logs."""
