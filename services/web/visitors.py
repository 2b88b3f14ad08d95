"""Who a place-web visitor is: PLACE_WEB_TOKEN_FILE's text parsed into token -> gateway user (pure).

Two forms. One word alone (the file ``openssl rand -hex 32 > FILE`` writes): every visitor with that token
is place-web's own gateway user (its Zenoh login, or PLACE_WEB_USER). Or one ``USER TOKEN`` pair per line
(``#`` starts a comment, blank lines are skipped): a visitor with a token acts as that user, listing,
watching, cancelling, fetching and submitting exactly the jobs the user's CLI may; ``operator`` sees and
cancels every job (where place-web's Zenoh login may use the operator's keys: on the local default, yes).
Tokens are at least 16 characters, none twice.
"""

from __future__ import annotations

import hmac

from placectl.errors import InputError
from placectl.schemas.keys import validate_id

MIN_TOKEN_CHARS = 16


def parse_tokens(text: str, source: str, default_user: str) -> dict[str, str]:
    """``{token: user}`` from a token file's ``text`` (``source`` names it in errors); InputError naming the
    line of the first problem. One bare token maps to ``default_user``."""
    pairs: list[tuple[int, list[str]]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        words = raw.split("#", 1)[0].split()
        if words:
            pairs.append((number, words))
    if not pairs:
        raise InputError(f"{source}: no token: write one token, or one `USER TOKEN` line per person")
    if len(pairs) == 1 and len(pairs[0][1]) == 1:
        number, (token,) = pairs[0]
        return {_checked_token(token, source, number): default_user}
    tokens: dict[str, str] = {}
    for number, words in pairs:
        if len(words) != 2:
            raise InputError(
                f"{source}:{number}: expected `USER TOKEN` (two words: a gateway user and that person's token); "
                f"got {len(words)} word(s)"
            )
        user = validate_id(words[0], what=f"{source}:{number}: user")
        token = _checked_token(words[1], source, number)
        if token in tokens:
            raise InputError(
                f"{source}:{number}: this token is also user {tokens[token]!r}'s: each person needs their own"
            )
        tokens[token] = user
    return tokens


def _checked_token(token: str, source: str, number: int) -> str:
    if len(token) < MIN_TOKEN_CHARS:
        raise InputError(
            f"{source}:{number}: a token must be at least {MIN_TOKEN_CHARS} characters (e.g. `openssl rand -hex 32`);"
            f" got {len(token)}"
        )
    return token


def visitor_of(given: bytes, tokens: dict[bytes, str]) -> str | None:
    """The user whose token ``given`` is (None: nobody's). Every token is compared, in constant time each."""
    found = None
    for token, user in tokens.items():
        if hmac.compare_digest(given, token) and found is None:
            found = user
    return found
