"""A message the I/O process cannot handle is dropped, counted and reported with its cause."""
from motorik.runtime.io.ring import handoff as H
from motorik.runtime.io.ring.ring import Ring
from motorik.runtime.io.ring.writer_main import Writer


def test_a_message_that_cannot_be_decoded_is_reported_with_its_cause(capsys):
    ring = Ring.create(1 << 16)
    writer = Writer({"robot": "panda"}, ring, None)
    sent = []
    writer._publish_event = lambda t, kind, message, **kw: sent.append((kind, message))
    writer.handle(H.EVENT, b"\x00not marshal data", 0)  # fails raw and again cleaned
    assert writer.bad == 1
    (kind, message), = sent
    assert kind == "fault" and message.startswith("the I/O process could not handle a message (kind ")
    # the cause, not 'NoneType: None' (format_exc after the except block has nothing to format)
    assert "ValueError" in message and "NoneType" not in message
    err = capsys.readouterr().err
    assert "dropped:" in err and "Traceback" in err and "marshal" in err
    writer.handle(H.EVENT, b"\x00again", 0)  # the drain goes on
    assert writer.bad == 2 and len(sent) == 2
