#!/usr/bin/env python3
"""Add or remove a person (a CLI user) in the production router's access control: python3 users.py ...

    python3 deploy/zenoh/users.py add alice [--web] [--router FILE] [--users-file FILE --password-file FILE]
    python3 deploy/zenoh/users.py remove alice [--router FILE] [--users-file FILE]
    python3 deploy/zenoh/users.py grant-web alice | revoke-web alice [--router FILE]
    python3 deploy/zenoh/users.py list [--router FILE]

zenoh 1.10's access control cannot put the login name into a key expression, so each user gets a block
of its own in router.json5: two rules (its gateway key place/gateway/<name>/* and its jobs' progress
place/job/<name>/*/progress), a subject (its login) and a policy (those rules plus the CLI's shared ones),
each between ``// user <name> {`` and ``// } user <name>`` comments, inserted above the ``@users-...``
marker lines. ``--web`` (or ``grant-web`` later) also lets place-web's login (``web``) use that
person's keys, so that a visitor whose place-web token names the person (PLACE_WEB_TOKEN_FILE's ``alice TOKEN``
line) sees exactly the person's jobs through the dashboard: one more policy, between ``// web <name> {`` and
``// } web <name>``, inside the person's policy block. With --users-file it also appends ``<name>:<password>``
(a new random password) to the router's users file and writes the password, alone, to --password-file (mode
0600) for that person.
The router reads both files at start only: restart it afterwards; for Kubernetes run
deploy/k8s/sync-zenoh.sh and update the users Secret. Standard library only (runs without placectl).
"""

from __future__ import annotations

import argparse
import os
import re
import secrets
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
NAME = re.compile(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]{0,63}")  # schemas/keys.py validate_id: a key chunk
RESERVED = ("gateway", "encoder", "learner", "worker", "operator", "web")  # the services' and the operator's logins
MARKERS = {
    "rules": "// @users-rules:",
    "subjects": "// @users-subjects:",
    "policies": "// @users-policies:",
}
SHARED_RULES = ("cli-ask-tokens", "cli-see-tokens", "cli-ask-worker-info", "cli-receive-worker-info")


class UsageError(Exception):
    """A one-line refusal (exit 2)."""


def check_name(name: str) -> str:
    if not NAME.fullmatch(name) or ".." in name:
        raise UsageError(
            f"invalid user name {name!r}: 1-64 characters of A-Z a-z 0-9 _ - . (not starting with '.', no '..')"
        )
    if name in RESERVED:
        raise UsageError(f"{name!r} is a service's or the operator's login; choose another name")
    return name


def blocks(name: str) -> dict[str, str]:
    """The text inserted above each marker for user ``name`` (indented as router.json5)."""
    keys = f'["place/gateway/{name}/*", "place/job/{name}/*/progress"]'
    rules = (
        f"      // user {name} {{\n"
        f'      {{ id: "user-{name}-ask", messages: ["query", "declare_subscriber"], flows: ["ingress"],\n'
        f'        permission: "allow", key_exprs: {keys} }},\n'
        f'      {{ id: "user-{name}-receive", messages: ["reply", "put"], flows: ["egress"],\n'
        f'        permission: "allow", key_exprs: {keys} }},\n'
        f"      // }} user {name}\n"
    )
    subjects = (
        f'      // user {name} {{\n      {{ id: "user-{name}", usernames: ["{name}"] }},\n      // }} user {name}\n'
    )
    shared = ", ".join(f'"{r}"' for r in SHARED_RULES)
    policies = (
        f"      // user {name} {{\n"
        f'      {{ id: "user-{name}", subjects: ["user-{name}"],\n'
        f'        rules: ["user-{name}-ask", "user-{name}-receive",\n'
        f"                {shared}] }},\n"
        f"      // }} user {name}\n"
    )
    return {"rules": rules, "subjects": subjects, "policies": policies}


def web_block(name: str) -> str:
    """The policy that lets place-web (subject ``webs``) use user ``name``'s rules."""
    return (
        f"      // web {name} {{\n"
        f'      {{ id: "web-as-{name}", subjects: ["webs"], rules: ["user-{name}-ask", "user-{name}-receive"] }},\n'
        f"      // }} web {name}\n"
    )


def web_users_in(text: str) -> list[str]:
    """The users place-web may act as."""
    return sorted(set(re.findall(r"^\s*// web (\S+) \{$", text, flags=re.M)))


def grant_web(text: str, name: str) -> str:
    """``text`` with place-web allowed user ``name``'s keys (inside the user's policy block)."""
    if name not in users_in(text):
        raise UsageError(f"user {name!r} is not in the router config; add it first")
    if name in web_users_in(text):
        raise UsageError(f"place-web may already act as {name!r}")
    n = re.escape(name)
    policy = re.compile(
        rf'(^[ \t]*// user {n} \{{\n[ \t]*\{{ id: "user-{n}", subjects:.*?)(^[ \t]*// \}} user {n}\n)', re.M | re.S
    )
    new, count = policy.subn(lambda m: m[1] + web_block(name) + m[2], text, count=1)
    if count != 1:
        raise UsageError(f"user {name!r}'s policy block is not where users.py puts it; edit the router config by hand")
    return new


def revoke_web(text: str, name: str) -> str:
    """``text`` without place-web's policy for user ``name``."""
    if name not in web_users_in(text):
        raise UsageError(f"place-web may not act as {name!r}; nothing to revoke")
    n = re.escape(name)
    return re.sub(rf"^[ \t]*// web {n} \{{\n.*?^[ \t]*// \}} web {n}\n", "", text, flags=re.M | re.S)


def users_in(text: str) -> list[str]:
    """The users that have blocks in a router config's text."""
    return sorted(set(re.findall(r"^\s*// user (\S+) \{$", text, flags=re.M)))


def add(text: str, name: str) -> str:
    """``text`` with user ``name``'s blocks inserted above the markers."""
    if name in users_in(text):
        raise UsageError(f"user {name!r} is already in the router config")
    lines = text.splitlines(keepends=True)
    for part, marker in MARKERS.items():
        at = [i for i, line in enumerate(lines) if line.strip().startswith(marker)]
        if len(at) != 1:
            raise UsageError(f"the router config has {len(at)} lines starting {marker!r}; expected exactly one")
        lines.insert(at[0], blocks(name)[part])
    return "".join(lines)


def remove(text: str, name: str) -> str:
    """``text`` without user ``name``'s blocks."""
    if name not in users_in(text):
        raise UsageError(f"user {name!r} is not in the router config")
    pattern = re.compile(
        rf"^[ \t]*// user {re.escape(name)} \{{\n.*?^[ \t]*// \}} user {re.escape(name)}\n", re.M | re.S
    )
    return pattern.sub("", text)


def add_login(users_file: Path, password_file: Path, name: str) -> None:
    """Append ``name:<new password>`` to the users file; the password alone to ``password_file`` (0600)."""
    listed = (
        [line.partition(":")[0].strip() for line in users_file.read_text().splitlines()] if users_file.exists() else []
    )
    if name in listed:
        raise UsageError(f"user {name!r} is already in {users_file}")
    if password_file.exists():
        raise UsageError(f"{password_file} exists; not overwritten")
    password = secrets.token_urlsafe(24)
    fd = os.open(password_file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(password + "\n")
    old = users_file.read_text() if users_file.exists() else ""
    users_file.write_text(old + ("" if not old or old.endswith("\n") else "\n") + f"{name}:{password}\n")


def remove_login(users_file: Path, name: str) -> None:
    kept = [line for line in users_file.read_text().splitlines() if line.partition(":")[0].strip() != name]
    users_file.write_text("".join(f"{line}\n" for line in kept))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="users.py", description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("add", "remove", "grant-web", "revoke-web", "list"))
    parser.add_argument("name", nargs="?")
    parser.add_argument("--web", action="store_true", help="add: let place-web act as this person (grant-web)")
    parser.add_argument("--router", type=Path, default=HERE / "router.json5", help="router.json5 to edit in place")
    parser.add_argument("--users-file", type=Path, help="the router's users file (user:password lines)")
    parser.add_argument("--password-file", type=Path, help="add: write the new user's password here (0600)")
    args = parser.parse_args(argv)
    try:
        text = args.router.read_text()
        if args.action == "list":
            web = set(web_users_in(text))
            print("\n".join(f"{u}{' (web)' if u in web else ''}" for u in users_in(text)))
            return 0
        if args.name is None:
            raise UsageError(f"{args.action} needs a user name")
        name = check_name(args.name)
        if args.action == "add":
            if (args.users_file is None) != (args.password_file is None):
                raise UsageError("give --users-file and --password-file together (or neither)")
            new = add(text, name)
            if args.web:
                new = grant_web(new, name)
            if args.users_file is not None:
                add_login(args.users_file, args.password_file, name)
        elif args.action == "grant-web":
            new = grant_web(text, name)
        elif args.action == "revoke-web":
            new = revoke_web(text, name)
        else:
            new = remove(text, name)
            if args.users_file is not None:
                remove_login(args.users_file, name)
        args.router.write_text(new)
    except (UsageError, OSError) as err:
        print(f"users.py: error: {err}", file=sys.stderr)
        return 2
    done = {
        "add": f"user {name!r} added to" + (" (place-web may act as them)" if args.web else ""),
        "remove": f"user {name!r} removed from",
        "grant-web": f"place-web may act as {name!r} in",
        "revoke-web": f"place-web may no longer act as {name!r} in",
    }[args.action]
    print(f"users.py: {done} {args.router}; restart the router (and run deploy/k8s/sync-zenoh.sh)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
