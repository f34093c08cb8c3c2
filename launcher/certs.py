"""``swarm certs``: a run's certificate authority and one key and certificate per member.

Mutual TLS across hosts: the router and every member hold a certificate signed by the run's
own CA (made here, with the ``cryptography`` library; the CA's key is written beside them so
the operator can keep it or delete it). A member's certificate carries its user name
(``agent-3``) as common name, which the router's access rules match; the router's carries
the addresses clients reach it by. Keys are written 0600, in a directory only the user
enters; each host needs ``ca.pem`` and its members' ``.pem``/``.key`` only.
"""

from __future__ import annotations

import datetime
import ipaddress
from collections.abc import Sequence
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from bus.access import CA_FILE, ROUTER, cert_files, username, write_private
from swarm.wire.keys import Member

__all__ = ["write_certs"]

_VALID = datetime.timedelta(days=30)


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _key_pem(key: ec.EllipticCurvePrivateKey) -> str:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption()).decode("ascii")


def _san(host: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def write_certs(members: Sequence[Member], router_hosts: Sequence[str], directory: Path,
                run_id: str) -> None:
    """The CA, the router's certificate (for ``router_hosts``) and one per member."""
    directory.mkdir(mode=0o700, parents=True)
    now = datetime.datetime.now(datetime.UTC)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = _name(f"swarm run {run_id} CA")
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name)
          .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
          .not_valid_before(now).not_valid_after(now + _VALID)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .sign(ca_key, hashes.SHA256()))
    (directory / CA_FILE).write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    write_private(directory / "ca.key", _key_pem(ca_key))
    leaves = [(ROUTER, [_san(h) for h in router_hosts])]
    leaves += [(username(*m), [x509.DNSName(username(*m))]) for m in members]
    for cn, sans in leaves:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (x509.CertificateBuilder().subject_name(_name(cn)).issuer_name(ca_name)
                .public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(now).not_valid_after(now + _VALID)
                .add_extension(x509.SubjectAlternativeName(sans), critical=False)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                      ExtendedKeyUsageOID.CLIENT_AUTH]),
                               critical=False)
                .sign(ca_key, hashes.SHA256()))
        pem, key_path = cert_files(directory, cn)
        pem.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        write_private(key_path, _key_pem(key))
