"""Who may use the OPC UA server: anonymous on a loopback address only, else username/password.

A users file maps each username to the SHA-256 hex digest of its password; given, anonymous
access is off and only username/password tokens are accepted (`Users`).
"""
from __future__ import annotations

import hashlib
import hmac
import ipaddress
from typing import Optional

from asyncua.crypto.permission_rules import User, UserRole
from asyncua.server.user_managers import UserManager

from drill_twin.errors import ConfigError
from drill_twin.model.params import read_yaml

__all__ = ['Users', 'check_bind', 'load_users']


def _is_loopback(address: str) -> bool:
    if address == 'localhost':
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False


def check_bind(address: str, users: Optional[dict]) -> None:
    """Refuse a bind off this host without users (ConfigError naming the address)."""
    if not _is_loopback(address) and not users:
        raise ConfigError('--address', address, 'a loopback address (127.0.0.1), or --users '
                          'FILE: a bind off this host needs username/password access')


def load_users(path: Optional[str]) -> dict[str, str]:
    """Read a users file: a YAML mapping username -> SHA-256 hex digest of the password."""
    if path is None:
        return {}
    raw = read_yaml(path, '--users')
    if not isinstance(raw, dict) or not raw:
        raise ConfigError('--users', path, 'a YAML mapping of username -> sha256 hex of the '
                          'password')
    for name, digest in raw.items():
        ok = isinstance(digest, str) and len(digest) == 64 and \
            all(c in '0123456789abcdef' for c in digest.lower())
        if not isinstance(name, str) or not ok:
            raise ConfigError(f'--users {name}', digest, 'a 64-digit sha256 hex digest')
    return {name: digest.lower() for name, digest in raw.items()}


class Users(UserManager):
    """Username/password tokens checked against SHA-256 digests; anything else is refused."""

    def __init__(self, users: dict[str, str]) -> None:
        self._users = users

    def get_user(self, iserver, username=None, password=None, certificate=None):
        digest = self._users.get(username or '')
        if digest is None or password is None:
            return None
        given = password.encode() if isinstance(password, str) else bytes(password)
        if not hmac.compare_digest(hashlib.sha256(given).hexdigest(), digest):
            return None
        return User(role=UserRole.User, name=username)
