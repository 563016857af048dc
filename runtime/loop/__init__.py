"""motorik.runtime.loop: the tick and its record, real-time pacing, safety (hold, faults).

``tick`` (`Runtime`: one tick = graph step -> primitives -> Gauss stack -> DART), ``record``
(`TickRecord`), ``config`` (`RuntimeConfig`), ``pacing`` (wall clock, SCHED_FIFO),
``safety``. Imports only the control room; records leave through the ``on_record``
callback, so the loop knows nothing of Zenoh or MCAP.
"""
