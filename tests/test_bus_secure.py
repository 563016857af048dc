"""Off-host configs (runtime/config/*.json5) on loopback: user/password authentication, the
deny-by-default access-control list (only operators may command), and TLS."""
from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

import motorik.runtime as runtime_pkg
from motorik.runtime.io import Bus, CommandError, Keys, call, free_port, open_session, query_info, session_config
from motorik.runtime.io.wire.schemas import StateEncoder

CONFIG = Path(runtime_pkg.__file__).parent / "config"


def wait_for(pred, timeout=5.0, step=0.01):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step)
    return pred()


def _robot_config(tmp_path: Path, port: int, *, tls: Path | None) -> zenoh.Config:
    """The shipped robot.json5 with this test's port, dictionary and (for TLS) certificates."""
    users = tmp_path / "users.txt"
    users.write_text("operator:op-secret\nviewer:view-secret\n")
    cfg = session_config(CONFIG / "robot.json5")
    cfg.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(users)))
    if tls is None:  # same ACL and authentication over plain TCP
        cfg.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    else:
        cfg.insert_json5("listen/endpoints", json.dumps([f"tls/127.0.0.1:{port}"]))
        for key, name in [("root_ca_certificate", "ca.pem"), ("listen_private_key", "robot.key"), ("listen_certificate", "robot.pem")]:
            cfg.insert_json5(f"transport/link/tls/{key}", json.dumps(str(tls / name)))
    return cfg


def _client_config(port: int, user: str | None, password: str | None, *, tls: Path | None, role: str = "operator") -> zenoh.Config:
    if tls is None:
        cfg = session_config(connect=f"tcp/127.0.0.1:{port}")
    else:
        cfg = session_config(CONFIG / f"{role}.json5")
        cfg.insert_json5("connect/endpoints", json.dumps([f"tls/127.0.0.1:{port}"]))
        cfg.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(tls / "ca.pem")))
    if user is not None:
        cfg.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return cfg


def _probe(robot_bus: Bus, client: zenoh.Session, *, expect_state: bool) -> tuple[int, object]:
    """Publish state for a while; return (samples the client got, result of a `status` call or the CommandError)."""
    got: list[bytes] = []
    sub = client.declare_subscriber(robot_bus.keys.state, lambda s: got.append(s.payload.to_bytes()))
    enc, q = StateEncoder(), np.zeros(7)
    end = time.monotonic() + (3.0 if expect_state else 0.4)
    i = 0
    while time.monotonic() < end and not (expect_state and got):
        robot_bus.publish_state(enc.encode(i * 1e-3, "hold", [], q, q, q, {}, 0.0, 0, 0))
        i += 1
        time.sleep(0.005)
    try:
        result = call(client, "panda", "status", timeout=0.4)
    except CommandError as exc:
        result = exc
    sub.undeclare()
    return len(got), result


CASES = {"anonymous": (None, None, "operator"), "wrong password": ("operator", "nope", "operator"),
         "viewer": ("viewer", "view-secret", "viewer"), "operator": ("operator", "op-secret", "operator")}


def _run_matrix(tmp_path: Path, tls: Path | None, cases=tuple(CASES)) -> None:
    port = free_port()
    robot = zenoh.open(_robot_config(tmp_path, port, tls=tls))
    bus = Bus(robot, "panda")
    bus.serve(lambda verb, body: {"verb": verb})
    try:
        for name in cases:
            user, pw, role = CASES[name]
            client = zenoh.open(_client_config(port, user, pw, tls=tls, role=role))
            try:
                authenticated = name in ("viewer", "operator")
                assert wait_for(lambda: bool(list(client.info.peers_zid())), 3.0 if authenticated else 0.3) == authenticated, name
                n, result = _probe(bus, client, expect_state=authenticated)
                if not authenticated:
                    assert n == 0, f"{name} received state"
                    assert isinstance(result, CommandError) and result.code == "timeout", f"{name} could command: {result}"
                elif name == "viewer":
                    assert n > 0, "viewer received no state"
                    assert query_info(client, "panda", timeout=3.0)["robot"] == "panda"
                    assert isinstance(result, CommandError) and result.code == "timeout", f"viewer could command: {result}"
                    # nor may a viewer spoof state: its put never reaches the robot
                    spoofed: list = []
                    s = robot.declare_subscriber(Keys("panda").state, spoofed.append)
                    client.put(Keys("panda").state, b"{}")
                    time.sleep(0.2)
                    s.undeclare()
                    assert spoofed == []
                else:
                    assert n > 0 and result == {"verb": "status"}, (n, result)
            finally:
                client.close()
    finally:
        bus.close()
        robot.close()


def test_acl_and_auth_over_tcp(tmp_path):
    """Same robot.json5 (ACL + user/password), plain TCP listener: who sees and who commands."""
    _run_matrix(tmp_path, tls=None)


def _make_certs(d: Path) -> None:
    """A throwaway CA and a robot certificate for 127.0.0.1 (openssl CLI, ~50 ms)."""
    def ossl(*args):
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True)
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    ossl("req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=motorik test CA")
    ossl("req", *ec, "-keyout", "robot.key", "-out", "robot.csr", "-subj", "/CN=robot")
    (d / "ext.cnf").write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\nbasicConstraints=CA:FALSE\n"
                               "extendedKeyUsage=serverAuth,clientAuth\n")
    ossl("x509", "-req", "-in", "robot.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
         "-out", "robot.pem", "-days", "2", "-extfile", "ext.cnf")


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl CLI to make test certificates")
def test_shipped_tls_configs(tmp_path):
    """robot.json5 / operator.json5 / viewer.json5 as shipped (TLS + auth + ACL), only paths and port changed."""
    certs = tmp_path / "tls"
    certs.mkdir()
    _make_certs(certs)
    _run_matrix(tmp_path, tls=certs, cases=("anonymous", "viewer", "operator"))
    # a plaintext client cannot even talk to the TLS listener; nor a TLS client that does not trust the CA
    port = free_port()
    robot = zenoh.open(_robot_config(tmp_path, port, tls=certs))
    try:
        with open_session(connect=f"tcp/127.0.0.1:{port}") as plain:
            assert not wait_for(lambda: bool(list(plain.info.peers_zid())), 0.3)
        cfg = _client_config(port, "operator", "op-secret", tls=certs)  # right credentials, ...
        cfg.insert_json5("transport/link/tls/root_ca_certificate", "null")  # ... but no trust in our CA
        with zenoh.open(cfg) as untrusting:
            assert not wait_for(lambda: bool(list(untrusting.info.peers_zid())), 0.3)
    finally:
        robot.close()
