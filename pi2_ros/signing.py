"""Run keys: who may give an executor work, and whose results and heartbeats count.

Any node on a ROS domain sees every request and can publish on every topic, and Jazzy's rclpy does not say
which writer sent a message, so a field copied from a request (an id, a token) proves nothing. What proves
a message's origin here is a secret: the learner and its executors hold the same *run key* (32 random
bytes in a file only its owner can read), and

- the learner signs every request batch (and single request) it sends; an executor serves only requests
  signed with its key;
- an executor signs every result and heartbeat; the learner takes only those signed with its key, and a
  result only for a request it sent to that executor under its current start (the request's ``nonce``,
  fresh at every learner start, is part of what the result is signed over).

A signature is HMAC-SHA256 (RFC 2104, :mod:`hmac`) over a canonical encoding of every field of the message
except ``signature`` itself (a fixed layout per message type: :class:`_Plan`), after the message type's name
and the context strings given (the nonce); it travels as 64 hex digits in the message's ``signature`` field.
What this stops and what it does not: docs/security.md.

Key files: ``pi2 train`` creates a fresh key for every run and hands its path to the processes it starts
(parameter ``key_file``). A node started by hand with ``key_file`` empty uses the key of this user on this
host, ``$ROS_HOME/pi2/run.key`` (``~/.ros/pi2/run.key``), created on first use; nodes on other hosts get a
copy of that file (like an SSH key) or their own ``key_file``.
"""

from __future__ import annotations

import array
import hashlib
import hmac
import operator
import os
import secrets
import struct
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.parameters import Param

__all__ = ["KEY_FILE_PARAM", "KeyFileError", "RunKey", "create_key_file", "default_key_path", "load_key"]

#: The parameter every node that signs or verifies declares.
KEY_FILE_PARAM = Param(
    "key_file", "", "file holding the run key that signs requests, results and heartbeats (mode 0600); "
    "empty: $ROS_HOME/pi2/run.key, created on first use (docs/security.md)")

KEY_BYTES = 32
_HEX_KEY = 2 * KEY_BYTES


class KeyFileError(ValueError):
    """A key file that cannot be used; the text names the file and what is wrong."""


def default_key_path() -> Path:
    """``$ROS_HOME/pi2/run.key`` (ROS_HOME defaults to ``~/.ros``, as for every ROS 2 tool)."""
    home = os.environ.get("ROS_HOME") or os.path.join(os.path.expanduser("~"), ".ros")
    return Path(home) / "pi2" / "run.key"


def create_key_file(path: Path | str) -> Path:
    """Write a new random run key to ``path`` (mode 0600; the folder is created 0700 if missing).

    The file appears complete or not at all, and an existing file is never replaced: two processes that
    create the same default key at once end up with the same key.

    Raises:
        FileExistsError: ``path`` exists already.
    """
    path = Path(path)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_hex(KEY_BYTES) + "\n")
        os.link(tmp, path)  # fails if path exists: never replaces a key someone already uses
    finally:
        tmp.unlink(missing_ok=True)
    return path


def load_key(path: Path | str = "") -> RunKey:
    """The run key in ``path``; empty: the default key (:func:`default_key_path`), created if missing.

    Raises:
        KeyFileError: the file is missing (a named one is never created here), readable or writable by
            others than its owner, or does not hold 64 hex digits.
    """
    if not str(path):
        path = default_key_path()
        if not path.exists():
            try:
                create_key_file(path)
            except FileExistsError:
                pass  # another process created it first: use that one
    path = Path(path).expanduser()
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError as exc:
        raise KeyFileError(f"run key file {path}: {exc.strerror}") from exc
    with os.fdopen(fd) as f:
        mode = os.fstat(f.fileno()).st_mode
        if mode & 0o077:
            raise KeyFileError(f"run key file {path} is open to other users (mode {mode & 0o777:04o}): "
                            f"chmod 600 {path}")
        text = f.read(_HEX_KEY + 2).strip()
    try:
        secret = bytes.fromhex(text)
    except ValueError:
        secret = b""
    if len(secret) != KEY_BYTES:
        raise KeyFileError(f"run key file {path} must hold {_HEX_KEY} hex digits")
    return RunKey(secret, str(path))


_SCALARS = {"boolean": "?", "octet": "B", "char": "B", "uint8": "B", "int8": "b", "uint16": "H", "int16": "h",
            "uint32": "I", "int32": "i", "uint64": "Q", "int64": "q", "float": "f", "double": "d"}
_LENGTH = struct.Struct("<Q")
_LITTLE = sys.byteorder == "little"


class _Plan:
    """How one message type is encoded for signing: its scalar fields packed in one block (a fixed layout),
    then its strings, numeric sequences, string sequences, nested messages and sequences of messages, in
    .msg order within each kind, each length-prefixed. The layout is fixed per type, so the encoding tells
    any two different messages of one type apart. ``signature`` fields are left out."""

    def __init__(self, cls: type) -> None:
        kinds: dict[str, list[str]] = {k: [] for k in ("scalar", "string", "array", "strings", "message",
                                                        "messages")}
        slots = set(cls.__slots__)
        codes = []
        for name, t in cls.get_fields_and_field_types().items():
            if name == "signature":
                continue
            if f"_{name}" not in slots:
                raise TypeError(f"{cls.__name__}.{name}: no slot _{name} to read it from")
            inner = t[len("sequence<"):-1] if t.startswith("sequence<") else None
            if t in _SCALARS:
                kinds["scalar"].append(name)
                codes.append(_SCALARS[t])
            elif t == "string":
                kinds["string"].append(name)
            elif inner in _SCALARS:
                kinds["array"].append(name)
            elif inner == "string":
                kinds["strings"].append(name)
            elif inner is not None:
                kinds["messages"].append(name)
            elif "/" in t:
                kinds["message"].append(name)
            else:
                raise TypeError(f"{cls.__name__}.{name}: cannot sign a field of type {t}")
        self.scalars = struct.Struct("<" + "".join(codes))
        # the generated classes keep each field in the slot "_<name>" behind a Python property: one C call
        # reads every field of a kind from the slots (signing costs a fraction of a serialization)
        self.get = {k: _getter(v) for k, v in kinds.items()}

    def encode(self, m: Any, out: list[bytes]) -> None:
        get = self.get
        out.append(self.scalars.pack(*get["scalar"](m)))
        for value in get["string"](m):
            data = value.encode("utf-8", "surrogatepass")
            out += (_LENGTH.pack(len(data)), data)
        for values in get["array"](m):
            if isinstance(values, np.ndarray):  # fixed-size arrays come as numpy
                values = array.array(values.dtype.char, values.tobytes())
            if not _LITTLE:
                values = array.array(values.typecode, values)
                values.byteswap()
            out += (_LENGTH.pack(len(values)), values.typecode.encode(), values.tobytes())
        for values in get["strings"](m):
            out.append(_LENGTH.pack(len(values)))
            for v in values:
                data = v.encode("utf-8", "surrogatepass")
                out += (_LENGTH.pack(len(data)), data)
        for value in get["message"](m):
            _encode(value, out)
        for values in get["messages"](m):
            out.append(_LENGTH.pack(len(values)))
            for v in values:
                _encode(v, out)


def _getter(names: list[str]) -> Callable[[Any], tuple[Any, ...]]:
    """A function returning the values of fields ``names`` of a message, as a tuple, from their slots."""
    if not names:
        return lambda m: ()
    if len(names) == 1:
        slot = f"_{names[0]}"
        return lambda m: (getattr(m, slot),)
    return operator.attrgetter(*(f"_{n}" for n in names))


_PLANS: dict[type, _Plan] = {}


def _encode(m: Any, out: list[bytes]) -> None:
    cls = type(m)
    plan = _PLANS.get(cls)
    if plan is None:
        plan = _PLANS[cls] = _Plan(cls)
    plan.encode(m, out)


class RunKey:
    """A run key: signs messages and checks their signatures (HMAC-SHA256, hex in ``signature``).

    Attributes:
        key_id: 8 hex digits naming the key (not secret): logs and ExecutorStatus.key_id say which key a
            node holds, so a node started with the wrong key file is easy to tell.
        source: where the key came from (for messages).
    """

    def __init__(self, secret: bytes, source: str = "") -> None:
        if len(secret) != KEY_BYTES:
            raise ValueError(f"a run key is {KEY_BYTES} bytes, got {len(secret)}")
        self._secret = secret
        self.source = source
        self.key_id = hashlib.sha256(b"pi2 run key id\0" + secret).hexdigest()[:8]

    @classmethod
    def generate(cls) -> RunKey:
        """A fresh random key that lives in memory only."""
        return cls(secrets.token_bytes(KEY_BYTES), "memory")

    def mac(self, m: Any, *context: str) -> str:
        """The signature of message ``m`` (every field but ``signature``) in ``context`` (e.g. a nonce)."""
        cls = type(m)
        name = f"{cls.__module__}.{cls.__name__}".encode()
        out = [_LENGTH.pack(len(name)), name, _LENGTH.pack(len(context))]
        for c in context:
            data = c.encode("utf-8", "surrogatepass")
            out += (_LENGTH.pack(len(data)), data)
        _encode(m, out)
        return hmac.new(self._secret, b"".join(out), hashlib.sha256).hexdigest()

    def sign(self, m: Any, *context: str) -> Any:
        """Set ``m.signature`` and return ``m``."""
        m.signature = self.mac(m, *context)
        return m

    def verify(self, m: Any, *context: str) -> bool:
        """Whether ``m.signature`` is this key's signature of ``m`` in ``context`` (constant-time compare)."""
        signature = m.signature
        if len(signature) != 64 or not signature.isascii():
            return False
        return hmac.compare_digest(signature, self.mac(m, *context))

    def __repr__(self) -> str:
        return f"RunKey(key_id={self.key_id!r}, source={self.source!r})"
