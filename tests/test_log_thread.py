"""BackgroundLog: the tick enqueues, a writer thread writes the same bytes in the same order."""
import json

import pytest

from motorik.runtime.log_thread import BackgroundLog
from motorik.runtime.mcap_log import McapLogger, is_complete, read_messages
from motorik.runtime.schemas import encode_event


def test_background_log_writes_everything_in_order(tmp_path):
    path = tmp_path / "bg.mcap"
    sent = [json.dumps({"t": i * 1e-3, "i": i}).encode() for i in range(3000)]
    with BackgroundLog(McapLogger(path, robot="panda")) as log:
        for i, p in enumerate(sent):
            log.log_state(p, i * 1e-3)
            if i % 500 == 0:
                log.log_event(encode_event(i * 1e-3, "mark", f"at {i}"), i * 1e-3, kind="mark", message=f"at {i}")
    assert is_complete(path)
    states = [m.data for m in read_messages(path, topics=["motorik/panda/state"])]
    assert states == sent  # byte for byte, in order
    events = [json.loads(m.data)["message"] for m in read_messages(path, topics=["motorik/panda/events"])]
    assert events == [f"at {i}" for i in range(0, 3000, 500)]


def test_a_writer_error_is_reported_at_close_not_in_the_tick(tmp_path):
    inner = McapLogger(tmp_path / "x.mcap", robot="panda")
    log = BackgroundLog(inner)
    inner.close()  # the file goes away under the writer: every write now fails
    log.log_state(b"{}", 0.0)  # never raises here
    log.log_state(b"{}", 0.001)
    with pytest.raises(Exception, match="write after close"):
        log.close()
    log.close()  # idempotent
