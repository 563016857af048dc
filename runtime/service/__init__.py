"""motorik.runtime.service: the long-lived things a user starts: the daemon, a run session, re-simulation.

They wire the loop to the I/O room (bus, log, live view) and own the lifecycle of both.
"""
