"""The login of a zenoh session and the files a config names: password files, the router's users file,
TLS certificates and keys (deploy/zenoh/README.md).

``password_file`` names a file holding the password (one line; surrounding whitespace and the newline are
dropped, as zenoh drops them in the router's users file), so no secret needs to be in a config file, on a
command line or in the environment. Files the config names are checked before zenoh sees them (zenoh would
say only "Unable to connect" for a missing CA file).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path

import zenoh

from placectl.errors import InputError, OptionError
from placectl.transport.config_values import get_value, set_value

MAX_PASSWORD_FILE_BYTES = 4096
LOGIN_ENV = {"user": "PLACE_ZENOH_USER", "password_file": "PLACE_ZENOH_PASSWORD_FILE"}
TLS_FILE_KEYS = (
    "root_ca_certificate",
    "listen_private_key",
    "listen_certificate",
    "connect_private_key",
    "connect_certificate",
)
_USER = re.compile(r"[^\s:]{1,128}")


def read_password_file(path: str | Path) -> str:
    """The password in ``path``: its one line without surrounding whitespace; InputError if unusable."""
    where = f"Zenoh password file {str(path)!r}"
    p = Path(path)
    if not p.exists():
        raise InputError(f"{where} does not exist: give the file that holds this service's Zenoh password")
    if not p.is_file():
        raise InputError(f"{where} is not a file: give the file that holds this service's Zenoh password")
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_PASSWORD_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError(f"cannot read {where}: {exc.strerror or exc}") from None
    if len(data) > MAX_PASSWORD_FILE_BYTES:
        raise InputError(f"{where} is over {MAX_PASSWORD_FILE_BYTES} bytes: it must hold the password only")
    try:
        password = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise InputError(f"{where} is not UTF-8 text: it must hold the password on one line") from None
    if not password:
        raise InputError(f"{where} is empty: it must hold the password on one line")
    if "\n" in password or "\r" in password:
        raise InputError(f"{where} has more than one line: it must hold the password only, on one line")
    return password


def login_from_env(environ: Mapping[str, str] | None = None) -> dict[str, str | None]:
    """``{"user": PLACE_ZENOH_USER, "password_file": PLACE_ZENOH_PASSWORD_FILE}`` (None where unset),
    for :func:`connect_session` in processes without their own settings class (the CLI)."""
    environ = os.environ if environ is None else environ
    return {arg: (environ.get(name, "").strip() or None) for arg, name in LOGIN_ENV.items()}


def readable_file(path: object, what: str, config_path: str | Path | None) -> None:
    where = f" ({what} in {str(config_path)!r})" if config_path is not None else f" ({what})"
    p = Path(str(path))
    if not p.is_file():
        raise InputError(f"file {str(path)!r}{where} does not exist")
    if not os.access(p, os.R_OK):
        raise InputError(f"file {str(path)!r}{where} is not readable by this user")


def check_files(config: zenoh.Config, config_path: str | Path | None) -> None:
    """The TLS files and the users file the config names must exist and be readable (zenoh would
    say only "Unable to connect" for a missing CA file)."""
    for key in TLS_FILE_KEYS:
        value = get_value(config, f"transport/link/tls/{key}")
        if value:
            readable_file(value, f"transport/link/tls/{key}", config_path)
    dictionary = get_value(config, "transport/auth/usrpwd/dictionary_file")
    if dictionary:
        readable_file(dictionary, "transport/auth/usrpwd/dictionary_file, the users file", config_path)
        check_users_file(dictionary)


def check_users_file(path: str | Path) -> list[str]:
    """The user names of a router's users file (``user:password`` lines, blank lines allowed, as zenoh
    reads it); InputError naming the line (never the password) for anything zenoh would refuse or a
    line that would let an empty password log in."""
    where = f"Zenoh users file {str(path)!r}"
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputError(f"cannot read {where}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{where} is not UTF-8 text: expected lines user:password") from None
    users: list[str] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        user, colon, password = line.partition(":")
        if not colon:
            raise InputError(f"{where} line {number}: expected user:password (no comments; blank lines are fine)")
        if not user.strip() or not password.strip():
            raise InputError(
                f"{where} line {number}: empty {'user name' if not user.strip() else 'password'} in user:password"
            )
        if user.strip() in users:
            raise InputError(
                f"{where} line {number}: user {user.strip()!r} listed twice (zenoh would keep only the last)"
            )
        users.append(user.strip())
    if not users:
        raise InputError(f"{where} lists no user: expected lines user:password")
    return users


def apply_login(config: zenoh.Config, user: str | None, password_file: str | Path | None) -> None:
    if user is not None:
        if not _USER.fullmatch(user):
            raise OptionError(f"invalid Zenoh user name {user!r}: 1-128 characters, no spaces and no ':'")
        set_value(config, "transport/auth/usrpwd/user", user)
    if password_file is not None:
        password = read_password_file(password_file)
        if not get_value(config, "transport/auth/usrpwd/user"):
            raise OptionError(
                "a Zenoh password file needs a user name: set --zenoh-user / PLACE_ZENOH_USER, "
                "or transport/auth/usrpwd/user in the config file"
            )
        set_value(config, "transport/auth/usrpwd/password", password)
    login_user = get_value(config, "transport/auth/usrpwd/user")
    if login_user and not get_value(config, "transport/auth/usrpwd/password"):
        raise OptionError(
            f"Zenoh user {login_user!r} has no password: give the file that holds it with "
            "--zenoh-password-file / PLACE_ZENOH_PASSWORD_FILE"
        )
