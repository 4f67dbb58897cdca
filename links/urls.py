"""Link URLs: one string names a transport, for ``hover-gs --link`` and ``hover-vehicle --link``.

=====================================  =====================================================================
``serial:/dev/ttyUSB0``                pyserial at 115200 8N1; ``serial:/dev/ttyUSB0:57600`` or ``?baud=57600``
``/dev/ttyUSB0`` ``/dev/rfcomm0,57600`` the same, MAVProxy's bare-path form (``,BAUD`` optional)
``udpin:0.0.0.0:14550`` (``udp:``)     listen for UDP; replies go to the last sender (MAVProxy/mavutil)
``udpout:127.0.0.1:14550``             send UDP to a listener
``tcp:127.0.0.1:5760``                 connect to a TCP listener (redials when it drops)
``tcpin:0.0.0.0:5760``                 listen for TCP clients (any number)
``zenoh:`` ``zenoh:tcp/127.0.0.1:7447`` zenoh peer: the vehicle listens on the endpoint, the ground station
                                       connects (default ``tcp/127.0.0.1:7447``)
``zenoh-client:tcp/10.0.0.2:7447``     zenoh client of a router (fleets); several endpoints comma-separated
``zenoh-router:tcp/0.0.0.0:7447``      this process is the zenoh router and an endpoint on it
``rfcomm:AA:BB:CC:DD:EE:FF[:CH]``      Bluetooth SPP (``links.bluetooth``; see docs/bluetooth.md)
=====================================  =====================================================================

Query parameters: ``profile=NAME`` (a link-shaper profile, :mod:`links.profiles`), ``seed=N``; zenoh also
``prefix=``, ``listen=``, ``connect=`` (comma-separated endpoints overriding the defaults), ``mode=``,
``scouting=multicast``, ``lowlatency=1`` (zenoh's low-latency unicast transport at this end: lower latency,
but a ``put`` blocks while the far end is not reading; both ends may differ).  Anything malformed is a :class:`LinkUrlError` (a :class:`links.transport.LinkError`) naming the URL and
what is wrong with it: a mistake in what the user typed, where a plain LinkError is a link that would not open.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from urllib.parse import parse_qsl

from .transport import LinkError

SCHEMES = ("serial", "udpin", "udp", "udpout", "tcp", "tcpin", "zenoh", "zenoh-client", "zenoh-router", "rfcomm")
_ZENOH_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/.+$")
_COMMON_PARAMS = {"profile", "seed"}
_TRUE_WORDS = {"1", "true", "yes", "on"}
_BOOL_WORDS = _TRUE_WORDS | {"0", "false", "no", "off"}
_PARAMS = {
    "serial": {"baud"},
    "zenoh": {"prefix", "listen", "connect", "mode", "scouting", "lowlatency"},
}


@dataclass(frozen=True)
class LinkSpec:
    url: str
    kind: str                    # serial | udp | tcp | zenoh | rfcomm
    scheme: str
    path: str | None = None      # serial device
    baud: int = 115200
    host: str | None = None
    port: int | None = None
    mode: str | None = None      # udp: in|out; tcp: client|server; zenoh: peer|client|router
    endpoints: tuple[str, ...] = ()   # zenoh endpoints given after the scheme
    params: dict = field(default_factory=dict)

    @property
    def profile(self) -> str | None:
        return self.params.get("profile")

    @property
    def seed(self) -> int | None:
        s = self.params.get("seed")
        return None if s is None else int(s)


class LinkUrlError(LinkError):
    """A link URL that does not parse (the user's typing, not the link: command lines exit 2 for it)."""


def _bad(url: str, why: str) -> LinkUrlError:
    return LinkUrlError(f"bad link URL {url!r}: {why}")


def _host_port(url: str, rest: str, scheme: str) -> tuple[str, int]:
    """HOST:PORT; port 0 (any free port) only for the listening forms."""
    host, sep, port = rest.rpartition(":")
    if not sep or not host:
        raise _bad(url, f"{scheme}: wants HOST:PORT, e.g. {scheme}:127.0.0.1:14550")
    host = host.strip("[]")
    try:
        p = int(port)
    except ValueError:
        raise _bad(url, f"port {port!r} is not a number") from None
    lo = 0 if scheme in ("udpin", "udp", "tcpin") else 1
    if not lo <= p < 65536:
        raise _bad(url, f"port {p} is outside {lo}-65535")
    return host, p


# A live link runs for hours: its shapers keep only their last writes (100,000 by default, ~25 MB a direction,
# grew the ground station's memory ~4 MB/min until full in a realtime run).  Nothing reads a live link's log
# but a debugger, so it keeps the last 100 (1000 records and their frames were ~0.4 MB of a realtime soak's
# first-minute growth).
LIVE_SHAPER_LOG = 100
_PORTED_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")


def _check_zenoh_endpoint(url: str, e: str, what: str = "") -> None:
    """A zenoh endpoint ``proto/address``: a known protocol, and for the IP ones HOST:PORT with a port in
    0-65535 (zenoh's own metadata after ``#`` or ``?`` is left to zenoh)."""
    where = f"{what}: " if what else ""
    if not _ZENOH_ENDPOINT.match(e):
        raise _bad(url, f"{where}{e!r} is not a zenoh endpoint like tcp/127.0.0.1:7447")
    proto, _, addr = e.partition("/")
    if proto not in _PORTED_PROTOCOLS:
        return
    addr = re.split(r"[#?]", addr, maxsplit=1)[0]
    host, sep, port = addr.rpartition(":")
    if not sep or not host or not port.isascii() or not port.isdigit():
        raise _bad(url, f"{where}{e!r} wants HOST:PORT after {proto}/, e.g. {proto}/127.0.0.1:7447")
    if not 0 <= int(port) <= 65535:
        raise _bad(url, f"{where}port {int(port)} in {e!r} is outside 0-65535")


def _int_param(url: str, name: str, value: str, lo: int = 1) -> int:
    try:
        v = int(value)
    except ValueError:
        raise _bad(url, f"{name} {value!r} is not a number") from None
    if v < lo:
        raise _bad(url, f"{name} must be at least {lo}")
    return v


def parse_url(url: str) -> LinkSpec:
    """Parse a link URL (see the module docstring) without opening anything."""
    if not isinstance(url, str) or not url.strip():
        raise _bad(str(url), "empty")
    url = url.strip()
    body, _, query = url.partition("?")
    try:
        params = dict(parse_qsl(query, keep_blank_values=True, strict_parsing=bool(query)))
    except ValueError:
        raise _bad(url, f"cannot parse the query {query!r}") from None

    # MAVProxy's bare device path: /dev/ttyUSB0 or /dev/ttyUSB0,57600
    if body.startswith("/") or body.startswith("./"):
        path, _, baud = body.partition(",")
        body = f"serial:{path}" + (f":{baud}" if baud else "")
    scheme, sep, rest = body.partition(":")
    scheme = scheme.lower()
    if not sep or scheme not in SCHEMES:
        raise _bad(url, f"unknown scheme {scheme!r}; use one of {', '.join(SCHEMES)} or a /dev/ path")
    kind = {"udpin": "udp", "udpout": "udp", "udp": "udp", "tcp": "tcp", "tcpin": "tcp",
            "zenoh-client": "zenoh", "zenoh-router": "zenoh"}.get(scheme, scheme)
    allowed = _COMMON_PARAMS | _PARAMS.get(kind, set())
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise _bad(url, f"unknown parameter {unknown[0]!r} (this scheme takes {', '.join(sorted(allowed))})")
    if "seed" in params:
        _int_param(url, "seed", params["seed"], lo=0)
    if "profile" in params:
        from .profiles import get_profile

        try:
            get_profile(params["profile"])
        except KeyError as exc:
            raise _bad(url, exc.args[0]) from None

    if kind == "serial":
        path, baud = rest, params.get("baud")
        m = re.match(r"^(?P<path>.+?):(?P<baud>\d+)$", rest)
        if m and not os.path.exists(rest):
            path, baud = m.group("path"), baud or m.group("baud")
        if not path:
            raise _bad(url, "serial: wants a device path, e.g. serial:/dev/ttyUSB0")
        b = _int_param(url, "baud", baud) if baud is not None else 115200
        return LinkSpec(url, "serial", scheme, path=path, baud=b, params=params)
    if kind == "udp":
        host, port = _host_port(url, rest, scheme)
        return LinkSpec(url, "udp", scheme, host=host, port=port, mode="out" if scheme == "udpout" else "in",
                        params=params)
    if kind == "tcp":
        host, port = _host_port(url, rest, scheme)
        return LinkSpec(url, "tcp", scheme, host=host, port=port, mode="server" if scheme == "tcpin" else "client",
                        params=params)
    if kind == "zenoh":
        endpoints = tuple(e for e in rest.split(",") if e)
        for name in ("listen", "connect"):
            if name in params:
                for e in (e for e in params[name].split(",") if e):
                    _check_zenoh_endpoint(url, e, name)
        for e in endpoints:
            _check_zenoh_endpoint(url, e)
        mode = {"zenoh": "peer", "zenoh-client": "client", "zenoh-router": "router"}[scheme]
        mode = params.get("mode", mode)
        if mode not in ("peer", "client", "router"):
            raise _bad(url, f"zenoh mode {mode!r} is not peer, client or router")
        if mode == "client" and not endpoints and "connect" not in params:
            raise _bad(url, "zenoh-client: wants the router's endpoint, e.g. zenoh-client:tcp/127.0.0.1:7447")
        if params.get("scouting", "multicast") != "multicast":
            raise _bad(url, "scouting can only be 'multicast' (it is off without the parameter)")
        if params.get("lowlatency", "0").lower() not in _BOOL_WORDS:
            raise _bad(url, f"lowlatency must be one of {', '.join(sorted(_BOOL_WORDS))}, "
                            f"not {params['lowlatency']!r}")
        return LinkSpec(url, "zenoh", scheme, mode=mode, endpoints=endpoints, params=params)
    if kind == "rfcomm":
        if not rest:
            raise _bad(url, "rfcomm: wants a Bluetooth address, e.g. rfcomm:AA:BB:CC:DD:EE:FF:1")
        parts = rest.split(":")
        if len(parts) == 7:          # ADDR:CH: RFCOMM channels are 1-30
            ch = parts[6]
            if not (ch.isascii() and ch.isdigit() and 1 <= int(ch) <= 30):
                raise _bad(url, f"RFCOMM channel {ch!r} is not 1-30")
        return LinkSpec(url, "rfcomm", scheme, path=rest, params=params)
    raise AssertionError(scheme)


def zenoh_config(spec: LinkSpec, role: str):
    """The :class:`links.zenoh_transport.ZenohConfig` a zenoh URL means for ``role``."""
    from .zenoh_transport import DEFAULT_ENDPOINT, ZenohConfig

    split = lambda s: tuple(e for e in s.split(",") if e)  # noqa: E731
    eps = spec.endpoints or (DEFAULT_ENDPOINT,)
    if spec.mode == "peer":
        listen, connect = (eps, ()) if role == "vehicle" else ((), eps)
    elif spec.mode == "client":
        listen, connect = (), eps
    else:  # router
        listen, connect = eps, ()
    if "listen" in spec.params:
        listen = split(spec.params["listen"])
    if "connect" in spec.params:
        connect = split(spec.params["connect"])
    return ZenohConfig(spec.mode, listen=listen, connect=connect,
                       multicast_scouting="scouting" in spec.params,
                       lowlatency=spec.params.get("lowlatency", "0").lower() in _TRUE_WORDS)


def open_transport(url: "str | LinkSpec", role: str = "gs", sysid: int = 1):
    """A transport for ``url`` (not started: ``start(clock, on_bytes)`` opens it)."""
    if role not in ("gs", "vehicle"):
        raise ValueError(f"role must be 'gs' or 'vehicle', got {role!r}")
    spec = url if isinstance(url, LinkSpec) else parse_url(url)
    name = spec.url
    if spec.kind == "serial":
        from .serial_transport import SerialTransport

        return SerialTransport(spec.path, spec.baud, name=name)
    if spec.kind == "udp":
        from .udp_transport import UdpTransport

        return UdpTransport(spec.host, spec.port, spec.mode, name=name)
    if spec.kind == "tcp":
        from .tcp_transport import TcpClientTransport, TcpServerTransport

        cls = TcpServerTransport if spec.mode == "server" else TcpClientTransport
        return cls(spec.host, spec.port, name=name)
    if spec.kind == "zenoh":
        from .zenoh_transport import DEFAULT_PREFIX, ZenohTransport

        return ZenohTransport(zenoh_config(spec, role), role=role, sysid=sysid,
                              prefix=spec.params.get("prefix", DEFAULT_PREFIX), name=name)
    if spec.kind == "rfcomm":
        try:
            from .bluetooth.transport import open_rfcomm_url
        except ImportError as exc:
            raise LinkError(f"{spec.url}: Bluetooth support is not available: {exc}") from None
        return open_rfcomm_url(spec.url.partition("?")[0])
    raise AssertionError(spec.kind)


def open_endpoint(url: "str | LinkSpec", clock, *, role: str, src_system: int, src_component: int = 1,
                  sysid: int = 1, shaper_profile=None, seed: int = 0, signing_key=None,
                  require_signing: bool = False, baud_pacing: float | None = None):
    """A started :class:`links.endpoint.MavEndpoint` on ``url``.

    ``role``: ``"gs"`` or ``"vehicle"`` (which zenoh keys, which half of a shaper profile is outgoing);
    ``sysid``: the vehicle's system id (zenoh keys); ``shaper_profile``: a profile name or
    :class:`~links.profiles.LinkProfile` to shape this end's traffic both ways (shape one end of a link only,
    or both directions are shaped twice); the URL's ``profile=`` is used when it is not given.
    ``signing_key``: 32 bytes or a key file path (:func:`links.signing.load_key`).
    """
    from .endpoint import MavEndpoint
    from .shaper import ShapedTransport, shapers_for
    from .signing import load_key

    spec = url if isinstance(url, LinkSpec) else parse_url(url)
    transport = open_transport(spec, role=role, sysid=sysid)
    profile = shaper_profile if shaper_profile is not None else spec.profile
    if spec.seed is not None and shaper_profile is None:
        seed = spec.seed
    if (profile is not None and profile != "none") or baud_pacing:
        up, down = shapers_for(profile or "none", seed, baud=baud_pacing, log_limit=LIVE_SHAPER_LOG)
        out_s, in_s = (up, down) if role == "gs" else (down, up)
        transport = ShapedTransport(transport, out_s, in_s)
    key = signing_key
    if key is not None and not isinstance(key, (bytes, bytearray)):
        key = load_key(key)
    ep = MavEndpoint(transport, clock, src_system=src_system, src_component=src_component, name=spec.url,
                     signing_key=None if key is None else bytes(key), require_signing=require_signing)
    return ep.start()
