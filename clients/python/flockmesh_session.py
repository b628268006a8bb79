"""Zenoh client sessions for the Python tools: mutual TLS and lab mode.

The same rule as the Rust binaries (coordinator/src/exposure.rs): a
session is *secured* (a tls/quic endpoint, the fleet CA and this party's
own certificate: mutual TLS), *local* (every endpoint on a loopback
address, multicast scouting off), or *open* -- anything else, which is
refused unless the user passes --lab, because anyone who reaches an open
mesh can command the fleet. The certificates are the ones
deploy/security/make-certs.sh makes: a bridge uses `<id>.bridge.pem`, the
only certificate the fleet's access control lets publish
robot/<id>/state.
"""

import ipaddress
import json
import sys

SECURE_PROTOCOLS = ("tls", "quic")
HOST_ONLY_PROTOCOLS = ("unixsock-stream", "unixpipe")


class Refused(ValueError):
    """The options do not make a session Flockmesh opens."""


def add_arguments(ap):
    """Adds --tls-ca, --tls-cert, --tls-key and --lab to an argparse parser."""
    ap.add_argument("--tls-ca", metavar="PEM", help="the fleet CA certificate (mutual TLS)")
    ap.add_argument("--tls-cert", metavar="PEM",
                    help="this party's certificate, e.g. uav1.bridge.pem for uav1's bridge")
    ap.add_argument("--tls-key", metavar="PEM", help="the private key of --tls-cert")
    ap.add_argument("--lab", action="store_true",
                    help="allow a plain endpoint off loopback (an unauthenticated lab mesh: "
                         "anyone who reaches it can command the fleet)")


def is_host_only(endpoint):
    """True when the endpoint can only be reached from this host."""
    proto, sep, rest = endpoint.partition("/")
    if not sep:
        return False
    if proto in HOST_ONLY_PROTOCOLS:
        return True
    address = rest.split("?")[0].split("#")[0]
    host, colon, port = address.rpartition(":")
    if not colon or not port.isdigit():
        host = address
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def client_config(endpoint, args):
    """The Zenoh configuration (a dict) of a client of `endpoint`, and the
    session's kind ("secured", "local" or "open"); raises Refused, naming
    the option or the endpoint, when the session may not open."""
    given = {"--tls-ca": args.tls_ca, "--tls-cert": args.tls_cert, "--tls-key": args.tls_key}
    proto = endpoint.partition("/")[0]
    secure = proto in SECURE_PROTOCOLS
    if secure or any(given.values()):
        missing = [flag for flag, value in given.items() if not value]
        if missing:
            raise Refused(f"endpoint {endpoint}: mutual TLS needs {', '.join(missing)}")
        if not secure:
            raise Refused(f"--tls-* given but endpoint {endpoint} is not tls or quic")
    conf = {
        "mode": "client",
        "connect": {"endpoints": [endpoint]},
        "scouting": {"multicast": {"enabled": False}},
    }
    if secure:
        conf["transport"] = {"link": {
            "protocols": [proto],
            "tls": {
                "root_ca_certificate": args.tls_ca,
                "enable_mtls": True,
                "connect_certificate": args.tls_cert,
                "connect_private_key": args.tls_key,
                "verify_name_on_connect": True,
            },
        }}
        return conf, "secured"
    if is_host_only(endpoint):
        return conf, "local"
    if not args.lab:
        raise Refused(
            f"refusing an unauthenticated session: endpoint {endpoint} is plain {proto} "
            "off loopback (anyone who reaches it can command the fleet); use a tls/ "
            "endpoint with --tls-ca/--tls-cert/--tls-key, or pass --lab for a lab mesh")
    print(f"warning: lab mode: the mesh at {endpoint} is unauthenticated; anyone who "
          "reaches it can command the fleet", file=sys.stderr)
    return conf, "open"


def open_client(zenoh, endpoint, args):
    """Opens a client session of `endpoint` under the rule above."""
    conf, _kind = client_config(endpoint, args)
    return zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
