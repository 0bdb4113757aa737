"""The example zenoh configurations (examples/zenoh/*.json5): with certificates of one CA, the control node reaches
its perception node over TLS; a plain TCP peer, and a peer whose certificate is not the control node's, do not."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest

pytest.importorskip("zenoh")

from byogg.net.session import NetConfig, callback, open_session  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "zenoh"


def _openssl(*args: str) -> None:
    subprocess.run(["openssl", *args], check=True, capture_output=True)


def _certs(d: Path) -> None:
    """A CA, and a key and certificate signed by it for the perception node, the control node and an intruder."""
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(d / "ca-key.pem"), "-out",
             str(d / "ca.pem"), "-days", "1", "-subj", "/CN=byogg-test-ca")
    (d / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    for name in ("perception", "control", "intruder"):
        _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(d / f"{name}-key.pem"), "-out",
                 str(d / f"{name}.csr"), "-subj", f"/CN={name}")
        _openssl("x509", "-req", "-in", str(d / f"{name}.csr"), "-CA", str(d / "ca.pem"), "-CAkey",
                 str(d / "ca-key.pem"), "-CAcreateserial", "-out", str(d / f"{name}.pem"), "-days", "1",
                 "-extfile", str(d / "ext.cnf"))


def _config(tmp: Path, example: str, certs: Path, key_as: str | None = None) -> str:
    text = (EXAMPLES / example).read_text().replace("/etc/byogg/certs", str(certs))
    if key_as is not None:
        text = text.replace("control-key.pem", f"{key_as}-key.pem").replace("control.pem", f"{key_as}.pem")
    out = tmp / f"{key_as or ''}{example}"
    out.write_text(text)
    return str(out)


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl program to make certificates")
def test_tls_with_client_certificates_and_access_control(tmp_path, endpoint):
    certs = tmp_path / "certs"
    certs.mkdir()
    _certs(certs)
    port = endpoint.rsplit(":", 1)[1]
    tls = f"tls/localhost:{port}"
    node = open_session(NetConfig(listen=(tls,), zenoh_config=_config(tmp_path, "perception.json5", certs)))
    got: list[bytes] = []
    sub = node.declare_subscriber("byogg/hannes/command", callback(lambda s: got.append(s.payload.to_bytes())))
    peers = {
        "control": open_session(NetConfig(connect=(tls,), zenoh_config=_config(tmp_path, "control.json5", certs))),
        "intruder": open_session(NetConfig(connect=(tls,), zenoh_config=_config(tmp_path, "control.json5", certs,
                                                                                 key_as="intruder"))),
        "plain": open_session(NetConfig(connect=(f"tcp/127.0.0.1:{port}",))),
    }
    try:
        time.sleep(1.5)
        for name, s in peers.items():
            s.put("byogg/hannes/command", name.encode())
        time.sleep(0.5)
        assert got == [b"control"]
    finally:
        sub.undeclare()
        for s in (*peers.values(), node):
            s.close()
