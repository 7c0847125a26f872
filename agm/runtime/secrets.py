"""Throwaway secrets for the secure profile: a CA, the router's TLS
certificate, and a random password per user.

    python -m agm.runtime.secrets configs/mug-secure.toml [--out DIR] [--user NAME ...]

writes into the settings' ``secrets_dir`` (or ``--out``):

    ca.pem                 the CA certificate every component trusts
    ca-key.pem             the CA's private key (keep it off the robot; needed only to issue more)
    router.pem, router-key.pem   the router's certificate (localhost, 127.0.0.1, "router") and key
    users.txt              user:password, one a line: zenoh's usrpwd dictionary_file (the router's)
    <user>.password        one user's password (give each component only its own)

Users: every component but the router (its ``zenoh_user``, default its name),
``operator`` (the agm tools), and any ``--user``.  Private keys and passwords
are written 0600 and must never be committed (.gitignore has configs/secure/secrets/).
Needs the ``cryptography`` package.  With your own PKI, put your files under
the same names instead.
"""

from __future__ import annotations

import argparse
import datetime
import ipaddress
import os
import secrets
import sys
from pathlib import Path


def _write(path: Path, data: bytes, private: bool = False) -> None:
    path.write_bytes(data)
    if private:
        os.chmod(path, 0o600)


def make_tls(out: Path, hosts: list[str], days: int = 365) -> None:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.UTC)
    start, end = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=days)

    def pem_key(k: ec.EllipticCurvePrivateKey) -> bytes:
        return k.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                               serialization.NoEncryption())

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "agm throwaway CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(start).not_valid_after(end)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                       data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                       crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    sans: list[x509.GeneralName] = []
    for h in hosts:
        try:
            sans.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            sans.append(x509.DNSName(h))
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, hosts[0])]))
            .issuer_name(ca_name).public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(start).not_valid_after(end)
            .add_extension(x509.SubjectAlternativeName(sans), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
            .sign(ca_key, hashes.SHA256()))
    pem = serialization.Encoding.PEM
    _write(out / "ca.pem", ca.public_bytes(pem))
    _write(out / "ca-key.pem", pem_key(ca_key), private=True)
    _write(out / "router.pem", cert.public_bytes(pem))
    _write(out / "router-key.pem", pem_key(key), private=True)


def make_users(out: Path, users: list[str]) -> dict[str, str]:
    pw = {u: secrets.token_urlsafe(18) for u in dict.fromkeys(users)}
    _write(out / "users.txt", "".join(f"{u}:{p}\n" for u, p in pw.items()).encode(), private=True)
    for u, p in pw.items():
        _write(out / f"{u}.password", p.encode() + b"\n", private=True)
    return pw


def make_secrets(out: Path, users: list[str], hosts: list[str] | None = None) -> dict[str, str]:
    out.mkdir(parents=True, exist_ok=True)
    make_tls(out, hosts or ["localhost", "127.0.0.1", "router"])
    return make_users(out, users)


def main(argv: list[str] | None = None) -> int:
    from .settings import load_settings

    ap = argparse.ArgumentParser(prog="python -m agm.runtime.secrets", description=__doc__.split("\n\n")[0])
    ap.add_argument("settings")
    ap.add_argument("--out", help="directory (default: the settings' secrets_dir)")
    ap.add_argument("--user", action="append", default=[], help="one more user (repeatable)")
    ap.add_argument("--host", action="append", default=[], help="a name the router is reached by (repeatable)")
    args = ap.parse_args(argv)
    st = load_settings(args.settings)
    out = Path(args.out) if args.out else st.secrets_dir
    if out is None:
        print("error: the settings have no [zenoh] secrets_dir; give --out", file=sys.stderr)
        return 2
    users = [c.get("zenoh_user", c["name"]) for c in st.components if c["role"] != "router"]
    pw = make_secrets(out, users + ["operator"] + args.user, args.host or None)
    print(f"wrote a CA, the router's certificate and {len(pw)} passwords ({', '.join(pw)}) to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
