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


def add_endpoint_arguments(ap):
    """Adds --connect and --listen (each repeatable) to an argparse parser."""
    ap.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                    help="Zenoh endpoint of an agent or router to connect to, e.g. "
                         "tls/localhost:7447 (repeatable)")
    ap.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                    help="Zenoh endpoint to listen on, making this session a peer "
                         "(repeatable)")


def open_session(zenoh, args):
    """Opens the session of --connect/--listen under the rule above."""
    conf, _kind = session_config(args.connect, args.listen, args)
    return zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))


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
    return session_config([endpoint], [], args)


def session_config(connect, listen, args):
    """The Zenoh configuration (a dict) of a session that connects to the
    `connect` endpoints and listens on the `listen` ones (a client when it
    only connects, a peer when it listens), and its kind ("secured",
    "local" or "open"). Every endpoint follows the rule above: all of them
    tls/quic with the three --tls-* files, or all host-only, or --lab.
    Raises Refused, naming the option or the endpoint, otherwise."""
    connect, listen = list(connect), list(listen)
    endpoints = connect + listen
    if not endpoints:
        raise Refused("give at least one endpoint to connect to or listen on")
    given = {"--tls-ca": args.tls_ca, "--tls-cert": args.tls_cert, "--tls-key": args.tls_key}
    protos = {e.partition("/")[0] for e in endpoints}
    secure = [e for e in endpoints if e.partition("/")[0] in SECURE_PROTOCOLS]
    if secure or any(given.values()):
        missing = [flag for flag, value in given.items() if not value]
        if missing:
            raise Refused(f"endpoint {(secure or endpoints)[0]}: mutual TLS needs {', '.join(missing)}")
        plain = [e for e in endpoints if e not in secure]
        if plain:
            raise Refused(f"--tls-* given but endpoint {plain[0]} is not tls or quic")
    conf = {
        "mode": "peer" if listen else "client",
        "scouting": {"multicast": {"enabled": False}},
    }
    if connect:
        conf["connect"] = {"endpoints": connect}
    if listen:
        conf["listen"] = {"endpoints": listen}
    if secure:
        tls = {
            "root_ca_certificate": args.tls_ca,
            "enable_mtls": True,
            "verify_name_on_connect": True,
        }
        if connect:
            tls["connect_certificate"] = args.tls_cert
            tls["connect_private_key"] = args.tls_key
        if listen:
            tls["listen_certificate"] = args.tls_cert
            tls["listen_private_key"] = args.tls_key
        conf["transport"] = {"link": {"protocols": sorted(protos), "tls": tls}}
        return conf, "secured"
    open_ones = [e for e in endpoints if not is_host_only(e)]
    if not open_ones:
        return conf, "local"
    endpoint = open_ones[0]
    proto = endpoint.partition("/")[0]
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
