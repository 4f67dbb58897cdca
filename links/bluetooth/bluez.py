"""A small BlueZ client over D-Bus (``jeepney``): adapters, devices, discovery, pairing, trust.

Speaks BlueZ's documented API -- ``org.freedesktop.DBus.ObjectManager`` on ``/``, ``org.bluez.Adapter1``,
``org.bluez.Device1`` and ``org.bluez.AgentManager1`` on ``/org/bluez`` -- on the system bus, or on the bus
named by ``$DBUS_SYSTEM_BUS_ADDRESS`` (which is how the tests point it at a private bus with a mock BlueZ).
Every failure a user can meet (no bus, no BlueZ, no adapter, unknown device, wrong PIN) is a one-line
:class:`links.transport.LinkError`.

One connection, one thread, no main loop: :meth:`BluezClient.call` sends a method call and reads messages
until its reply arrives, answering method calls addressed to the pairing agent on the way and handing
signals to whoever listens.  That is all pairing needs, because BlueZ asks the agent for the PIN while our
``Device1.Pair`` call is still waiting for its reply.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable

from jeepney import DBusAddress, MatchRule, MessageType, new_error, new_method_call
from jeepney.io.blocking import open_dbus_connection

from ..transport import LinkError
from .address import SPP_UUID, device_path, normalize_address
from .agent import PairingAgent, PairingSecrets

BLUEZ = "org.bluez"
OBJECT_MANAGER = "org.freedesktop.DBus.ObjectManager"
PROPERTIES = "org.freedesktop.DBus.Properties"
ADAPTER_IFACE = "org.bluez.Adapter1"
DEVICE_IFACE = "org.bluez.Device1"
AGENT_MANAGER_IFACE = "org.bluez.AgentManager1"
AGENT_MANAGER_PATH = "/org/bluez"
DEFAULT_SYSTEM_BUS = "unix:path=/var/run/dbus/system_bus_socket"

PAIRED_GRACE_S = 1.0   # after a successful Pair reply, how long a late Paired = true is waited for
_NO_SERVICE = ("org.freedesktop.DBus.Error.ServiceUnknown", "org.freedesktop.DBus.Error.NameHasNoOwner")


class DBusCallError(Exception):
    """An error reply to a method call: ``name`` (e.g. ``org.bluez.Error.AuthenticationFailed``), ``text``."""

    def __init__(self, name: str, text: str) -> None:
        super().__init__(f"{name}: {text}" if text else name)
        self.name, self.text = name, text


def system_bus_address() -> str:
    """The address we connect to: ``$DBUS_SYSTEM_BUS_ADDRESS`` or the standard system-bus socket."""
    return os.environ.get("DBUS_SYSTEM_BUS_ADDRESS", "") or DEFAULT_SYSTEM_BUS


@dataclass
class AdapterInfo:
    path: str
    address: str
    name: str
    powered: bool
    discovering: bool
    pairable: bool

    @property
    def hci(self) -> str:
        return self.path.rsplit("/", 1)[-1]


@dataclass
class DeviceInfo:
    path: str
    address: str
    name: str
    adapter: str
    paired: bool = False
    trusted: bool = False
    connected: bool = False
    blocked: bool = False
    rssi: int | None = None
    uuids: list[str] = field(default_factory=list)

    @property
    def has_spp(self) -> bool:
        """The device advertises the Serial Port Profile (UUID 0x1101)."""
        return SPP_UUID in (u.lower() for u in self.uuids)


def _unwrap(props: dict) -> dict:
    """``{name: (signature, value)}`` (jeepney's variants) -> ``{name: value}``."""
    return {k: (v[1] if isinstance(v, tuple) and len(v) == 2 and isinstance(v[0], str) else v)
            for k, v in props.items()}


def _adapter_from(path: str, p: dict) -> AdapterInfo:
    return AdapterInfo(path=path, address=str(p.get("Address", "")), name=str(p.get("Alias") or p.get("Name", "")),
                       powered=bool(p.get("Powered", False)), discovering=bool(p.get("Discovering", False)),
                       pairable=bool(p.get("Pairable", False)))


def _device_from(path: str, p: dict) -> DeviceInfo:
    rssi = p.get("RSSI")
    return DeviceInfo(path=path, address=str(p.get("Address", "")).upper(),
                      name=str(p.get("Alias") or p.get("Name") or ""), adapter=str(p.get("Adapter", "")),
                      paired=bool(p.get("Paired", False)), trusted=bool(p.get("Trusted", False)),
                      connected=bool(p.get("Connected", False)), blocked=bool(p.get("Blocked", False)),
                      rssi=None if rssi is None else int(rssi), uuids=[str(u) for u in p.get("UUIDs", [])])


class BluezClient:
    """BlueZ over one D-Bus connection.  ``bus``: a D-Bus address, default :func:`system_bus_address`."""

    def __init__(self, bus: str | None = None, timeout_s: float = 5.0) -> None:
        self.bus_address = bus or system_bus_address()
        self.timeout_s = float(timeout_s)
        self._objects: dict[str, Callable] = {}         # object path -> handler(msg) -> reply
        self._signal_listeners: list[Callable] = []
        try:
            self.conn = open_dbus_connection(bus=self.bus_address, auth_timeout=self.timeout_s)
        except (OSError, TimeoutError, ValueError, KeyError) as exc:
            raise LinkError(f"cannot reach the D-Bus system bus at {self.bus_address}: "
                            f"{exc.strerror if isinstance(exc, OSError) and exc.strerror else exc} "
                            "(is dbus running? BlueZ is reached through it)") from None

    # -- connection plumbing ----------------------------------------------------------------------
    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass

    def __enter__(self) -> "BluezClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def export(self, path: str, handler: Callable) -> None:
        """Answer method calls to ``path`` with ``handler(msg) -> reply message``."""
        self._objects[path] = handler

    def unexport(self, path: str) -> None:
        self._objects.pop(path, None)

    def _dispatch(self, msg) -> None:
        mtype = msg.header.message_type
        if mtype == MessageType.method_call:
            path = msg.header.fields.get(1)
            handler = self._objects.get(path)
            if handler is not None:
                reply = handler(msg)
            else:
                reply = new_error(msg, "org.freedesktop.DBus.Error.UnknownObject", "s", (f"no object {path}",))
            if not (msg.header.flags & 1):   # NO_REPLY_EXPECTED
                self.conn.send(reply)
        elif mtype == MessageType.signal:
            for fn in list(self._signal_listeners):
                fn(msg)

    def pump(self, duration_s: float) -> None:
        """Handle incoming messages (agent calls, signals) for ``duration_s`` seconds."""
        deadline = time.monotonic() + duration_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            try:
                msg = self.conn.receive(timeout=left)
            except TimeoutError:
                return
            self._dispatch(msg)

    def call_raw(self, path: str, iface: str, member: str, signature: str | None = None, body: tuple = (),
                 dest: str = BLUEZ, timeout_s: float | None = None) -> tuple:
        """Call a method and return its reply body; error replies raise :class:`DBusCallError`."""
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        msg = new_method_call(DBusAddress(path, bus_name=dest, interface=iface), member, signature, body)
        serial = next(self.conn.outgoing_serial)
        self.conn.send(msg, serial=serial)
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            try:
                if left <= 0:
                    raise TimeoutError
                reply = self.conn.receive(timeout=left)
            except TimeoutError:
                raise LinkError(f"BlueZ did not answer {iface}.{member} on {path} within {timeout_s:g} s") from None
            except (OSError, EOFError) as exc:
                raise LinkError(f"lost the D-Bus connection to {self.bus_address} during {member}: {exc}") from None
            if reply.header.fields.get(5) == serial:             # HeaderFields.reply_serial
                if reply.header.message_type == MessageType.error:
                    text = reply.body[0] if reply.body and isinstance(reply.body[0], str) else ""
                    raise DBusCallError(str(reply.header.fields.get(4)), text)
                return reply.body
            self._dispatch(reply)

    def call(self, path: str, iface: str, member: str, signature: str | None = None, body: tuple = (),
             timeout_s: float | None = None) -> tuple:
        """:meth:`call_raw` to BlueZ, with "BlueZ is not running" turned into a clear :class:`LinkError`."""
        try:
            return self.call_raw(path, iface, member, signature, body, timeout_s=timeout_s)
        except DBusCallError as exc:
            if exc.name in _NO_SERVICE:
                raise LinkError(f"BlueZ is not running: no {BLUEZ} on the system bus {self.bus_address} "
                                "(install bluez and start bluetoothd: systemctl start bluetooth)") from None
            raise

    def add_match(self, rule: MatchRule) -> None:
        self.call_raw("/org/freedesktop/DBus", "org.freedesktop.DBus", "AddMatch", "s", (rule.serialise(),),
                      dest="org.freedesktop.DBus")

    # -- objects -------------------------------------------------------------------------------------
    def managed_objects(self) -> dict[str, dict[str, dict]]:
        """``{path: {interface: {property: value}}}`` of everything BlueZ exports."""
        (objs,) = self.call("/", OBJECT_MANAGER, "GetManagedObjects")
        return {path: {iface: _unwrap(props) for iface, props in ifaces.items()} for path, ifaces in objs.items()}

    def adapters(self) -> list[AdapterInfo]:
        objs = self.managed_objects()
        return sorted((_adapter_from(p, i[ADAPTER_IFACE]) for p, i in objs.items() if ADAPTER_IFACE in i),
                      key=lambda a: a.path)

    def adapter(self, name: str | None = None) -> AdapterInfo:
        """The adapter ``name`` (``hci0`` or its address), or the first one; none -> :class:`LinkError`."""
        found = self.adapters()
        if not found:
            raise LinkError("no Bluetooth adapter: BlueZ is running but lists none "
                            "(plug in a Bluetooth dongle; check `rfkill list` and that the kernel has Bluetooth)")
        if name is None:
            return found[0]
        for a in found:
            if name in (a.hci, a.path) or name.upper() == a.address.upper():
                return a
        raise LinkError(f"no Bluetooth adapter {name!r}; BlueZ has {', '.join(a.hci for a in found)}")

    def devices(self, adapter: AdapterInfo | None = None) -> list[DeviceInfo]:
        objs = self.managed_objects()
        devs = [_device_from(p, i[DEVICE_IFACE]) for p, i in objs.items() if DEVICE_IFACE in i]
        if adapter is not None:
            devs = [d for d in devs if d.adapter == adapter.path or d.path.startswith(adapter.path + "/")]
        return sorted(devs, key=lambda d: d.address)

    def device(self, address: str, adapter: AdapterInfo | None = None) -> DeviceInfo:
        """The device with ``address`` BlueZ knows of; unknown -> :class:`LinkError` (scan first)."""
        addr = normalize_address(address)
        adapter = adapter or self.adapter()
        path = device_path(adapter.path, addr)
        objs = self.managed_objects()
        if path not in objs or DEVICE_IFACE not in objs[path]:
            raise LinkError(f"{addr}: BlueZ does not know this device on {adapter.hci}; "
                            f"switch it on and run `hover-gs bt scan` first")
        return _device_from(path, objs[path][DEVICE_IFACE])

    def set_property(self, path: str, iface: str, name: str, signature: str, value) -> None:
        self.call(path, PROPERTIES, "Set", "ssv", (iface, name, (signature, value)))

    # -- operations ----------------------------------------------------------------------------------
    def power_on(self, adapter: AdapterInfo) -> AdapterInfo:
        if not adapter.powered:
            try:
                self.set_property(adapter.path, ADAPTER_IFACE, "Powered", "b", True)
            except DBusCallError as exc:
                raise LinkError(f"{adapter.hci}: cannot power the adapter on ({bluez_error(exc)}); "
                                "check `rfkill list`") from None
            adapter = self.adapter(adapter.hci)
        return adapter

    def scan(self, adapter: AdapterInfo, duration_s: float = 8.0,
             on_found: Callable[[DeviceInfo], None] | None = None) -> list[DeviceInfo]:
        """Classic (BR/EDR) discovery for ``duration_s``; returns every device BlueZ knows afterwards.

        ``on_found`` is called for each device that appears during the scan (``InterfacesAdded``).
        """
        adapter = self.power_on(adapter)
        seen: list[DeviceInfo] = []

        def on_signal(msg) -> None:
            f = msg.header.fields
            if f.get(2) == OBJECT_MANAGER and f.get(3) == "InterfacesAdded":
                path, ifaces = msg.body
                if DEVICE_IFACE in ifaces and path.startswith(adapter.path + "/"):
                    dev = _device_from(path, _unwrap(ifaces[DEVICE_IFACE]))
                    seen.append(dev)
                    if on_found:
                        on_found(dev)

        self.add_match(MatchRule(type="signal", interface=OBJECT_MANAGER, member="InterfacesAdded"))
        self._signal_listeners.append(on_signal)
        try:
            # SPP serial plugs are classic Bluetooth: ask for BR/EDR inquiry only.
            self._adapter_call(adapter, "SetDiscoveryFilter", "a{sv}", ({"Transport": ("s", "bredr")},))
            self._adapter_call(adapter, "StartDiscovery")
            try:
                self.pump(duration_s)
            finally:
                self._adapter_call(adapter, "StopDiscovery")
        finally:
            self._signal_listeners.remove(on_signal)
        return self.devices(adapter)

    def _adapter_call(self, adapter: AdapterInfo, member: str, signature: str | None = None, body: tuple = ()):
        try:
            return self.call(adapter.path, ADAPTER_IFACE, member, signature, body)
        except DBusCallError as exc:
            raise LinkError(f"{adapter.hci}: {member} failed ({bluez_error(exc)})") from None

    def pair(self, address: str, secrets: PairingSecrets, adapter: AdapterInfo | None = None,
             timeout_s: float = 60.0) -> DeviceInfo:
        """Pair with ``address``, answering PIN/passkey/confirmation requests from ``secrets``.

        Registers our Agent1 as the default agent for the duration of the call.  Already paired is fine.
        """
        adapter = self.power_on(adapter or self.adapter())
        dev = self.device(address, adapter)
        if dev.paired:
            return dev
        agent = PairingAgent(secrets)
        self.export(agent.path, agent.handle)
        registered = False
        try:
            try:
                self.call(AGENT_MANAGER_PATH, AGENT_MANAGER_IFACE, "RegisterAgent", "os",
                          (agent.path, secrets.capability))
                registered = True
                self.call(AGENT_MANAGER_PATH, AGENT_MANAGER_IFACE, "RequestDefaultAgent", "o", (agent.path,))
            except DBusCallError as exc:
                why = ("; another pairing agent is registered (bluetoothctl, a desktop applet?): close it and retry"
                       if exc.name.endswith(".AlreadyExists") else "")
                raise LinkError(f"BlueZ refused our pairing agent ({bluez_error(exc)}){why}") from None
            try:
                self.call(dev.path, DEVICE_IFACE, "Pair", timeout_s=timeout_s)
            except DBusCallError as exc:
                raise LinkError(_pair_failure(dev, exc, secrets)) from None
        finally:
            if registered:
                try:
                    self.call(AGENT_MANAGER_PATH, AGENT_MANAGER_IFACE, "UnregisterAgent", "o", (agent.path,))
                except (DBusCallError, LinkError):
                    pass
            self.unexport(agent.path)
        dev = self.device(address, adapter)
        if not dev.paired:
            # BlueZ sets Paired before it replies to Pair; a late PropertiesChanged still counts
            self.pump(PAIRED_GRACE_S)
            dev = self.device(address, adapter)
        if not dev.paired:
            raise LinkError(f"pairing with {dev.address} ({dev.name or 'unnamed'}) failed: BlueZ's Device1.Pair "
                            f"replied without an error, yet the device's Paired property is false (no BlueZ error "
                            f"to report; agent capability {secrets.capability})")
        return dev

    def set_trusted(self, address: str, trusted: bool = True, adapter: AdapterInfo | None = None) -> DeviceInfo:
        """Mark a device trusted (BlueZ then accepts its connections without asking the agent)."""
        adapter = adapter or self.adapter()
        dev = self.device(address, adapter)
        try:
            self.set_property(dev.path, DEVICE_IFACE, "Trusted", "b", bool(trusted))
        except DBusCallError as exc:
            raise LinkError(f"{dev.address}: cannot set Trusted ({bluez_error(exc)})") from None
        return self.device(address, adapter)


def bluez_error(exc: DBusCallError) -> str:
    """BlueZ's own error, as it named it: ``org.bluez.Error.AuthenticationFailed: <its text, one line>``."""
    text = _one_line(exc.text)
    return f"{exc.name}: {text}" if text and text != exc.name else exc.name


def _pair_failure(dev: DeviceInfo, exc: DBusCallError, secrets: PairingSecrets) -> str:
    """What went wrong, in words, then BlueZ's own error name and text in parentheses."""
    who = f"pairing with {dev.address} ({dev.name or 'unnamed'}) failed"
    if secrets.refused:
        return f"{who}: {secrets.refused} ({bluez_error(exc)})"
    short = exc.name.rsplit(".", 1)[-1]
    hint = {
        "AuthenticationFailed": "wrong PIN or passkey",
        "AuthenticationRejected": "the device rejected the pairing",
        "AuthenticationCanceled": "pairing was cancelled",
        "AuthenticationTimeout": "the device did not answer in time (is it in pairing mode?)",
        "ConnectionAttemptFailed": "could not reach the device (is it on and in range?)",
        "AlreadyExists": "already paired",
        "InProgress": "another pairing is in progress",
    }.get(short)
    return f"{who}: {hint} ({bluez_error(exc)})" if hint else f"{who}: {bluez_error(exc)}"



def _one_line(text: str) -> str:
    """A D-Bus error text as one line (a Python service's error text can be a whole traceback)."""
    lines = [l.strip() for l in (text or "").strip().splitlines() if l.strip()]
    if not lines:
        return ""
    return lines[-1] if lines[0].startswith("Traceback") else lines[0]
