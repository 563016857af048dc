"""Outbound is remote too (issue 24, item 7): a non-loopback ``connect`` needs TLS + user/password, or --insecure.

A ``--zenoh-config`` with ``connect: tcp/<non-loopback>`` over plain TCP started with no warning
and no ``info.insecure``, and a third party at that router loaded and started a skill. Nothing
here opens a session to another host: the refusal comes from the configuration, before Zenoh.
"""
import os
import subprocess
import sys

import pytest

from motorik.runtime.io import WireError
from motorik.runtime.io.wire.session import INSECURE_WARNING, insecure_connectors, insecure_endpoints, session_config

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
REMOTE = "tcp/192.0.2.7:7447"  # TEST-NET-1: never routed


def test_a_plain_remote_connector_is_refused_from_a_flag_or_a_file(tmp_path):
    with pytest.raises(WireError) as e:
        session_config(connect=REMOTE, allow_remote=True)
    msg = str(e.value)
    assert e.value.code == "insecure" and msg.startswith(f"connect: {REMOTE} reaches other machines without TLS")
    assert "--insecure" in msg and "root_ca_certificate" in msg
    plain = tmp_path / "router.json5"
    plain.write_text(f'{{ mode: "peer", connect: {{ endpoints: ["{REMOTE}"] }} }}')
    with pytest.raises(WireError, match=f"connect: {REMOTE} reaches other machines"):
        session_config(plain)  # a config file does not bypass it (it did)
    per_mode = tmp_path / "per_mode.json5"
    per_mode.write_text(f'{{ connect: {{ endpoints: {{ peer: ["{REMOTE}"], router: [] }} }} }}')
    with pytest.raises(WireError, match="connect: "):
        session_config(per_mode)
    tls_no_auth = tmp_path / "tls_no_auth.json5"
    tls_no_auth.write_text('{ connect: { endpoints: ["tls/192.0.2.7:7447"] }, '
                           'transport: { link: { tls: { root_ca_certificate: "/x/ca.pem" } } } }')
    with pytest.raises(WireError, match="connect: tls/192.0.2.7:7447 reaches"):
        session_config(tls_no_auth)


def test_a_secure_or_explicitly_insecure_connector_is_accepted_and_named(tmp_path):
    secure = tmp_path / "operator.json5"
    secure.write_text('{ connect: { endpoints: ["tls/192.0.2.7:7447"] }, transport: { link: { tls: { '
                      'root_ca_certificate: "/x/ca.pem" } }, auth: { usrpwd: { user: "op", password: "pw" } } } }')
    assert insecure_connectors(session_config(secure)) == []
    assert insecure_connectors(session_config(connect="tcp/127.0.0.1:7447")) == []
    cfg = session_config(connect=REMOTE, insecure=True)
    assert insecure_connectors(cfg) == [REMOTE] and insecure_endpoints(cfg) == [REMOTE]
    assert "connecting to" in INSECURE_WARNING


def test_the_daemon_refuses_a_plain_remote_connector_before_anything_starts(tmp_path):
    cfg = tmp_path / "router.json5"
    cfg.write_text(f'{{ mode: "peer", listen: {{ endpoints: ["tcp/127.0.0.1:0"] }}, connect: {{ endpoints: ["{REMOTE}"] }} }}')
    out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--zenoh-config", str(cfg),
                          "--log-dir", str(tmp_path)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 2 and out.stdout == "", (out.stdout, out.stderr)
    assert f"connect: {REMOTE} reaches other machines without TLS" in out.stderr, out.stderr
