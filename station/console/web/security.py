"""Who may use the web console, and how a request that changes state proves it came from the
console's own page.

- Every request's ``Host`` must be one the console answers as (the loopback names, the bound
  address, ``[console] hosts``): a page elsewhere cannot reach it through a DNS name that
  points at the loopback interface (DNS rebinding).
- A request that changes state (POST) must carry the console's token in ``X-Station-Token``
  and, when a browser sent it, an ``Origin`` equal to the console's own. A page on another site
  can neither read the token nor set that header without a CORS preflight, which the console
  never answers.
- With a token in the configuration, every request but the login page and its assets also needs
  the session cookie that ``POST /api/login`` with that token gives (HttpOnly, SameSite=Strict,
  Secure under TLS), and the page carries a token derived from its session, never the
  configured one. Without one (the default, on loopback only), the page carries a token made
  afresh at every start.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import secrets
from dataclasses import dataclass, field

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
TOKEN_HEADER = "x-station-token"
SESSION_COOKIE = "station_session"


def host_name(host_header: str) -> str:
    """The name part of a ``Host`` header: ``[::1]:8080`` -> ``::1``, ``a.b:80`` -> ``a.b``."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[1:host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


@dataclass
class Guard:
    """The console's access rules (module docstring)."""

    bind: str
    configured_token: str | None = None
    hosts: tuple[str, ...] = ()
    tls: bool = False
    page_token: str = field(default_factory=lambda: secrets.token_urlsafe(32))
    _sessions: set[str] = field(default_factory=set)

    @property
    def needs_login(self) -> bool:
        return self.configured_token is not None

    def page_token_for(self, session: str | None) -> str:
        """The token the page carries for its state-changing requests: made at the start, or
        with a configured token, one derived from the page's session (so the page never holds
        the configured token itself)."""
        if not self.needs_login:
            return self.page_token
        return hmac.new(self.page_token.encode(), (session or "").encode(),
                        hashlib.sha256).hexdigest()

    def host_allowed(self, host_header: str) -> bool:
        name = host_name(host_header)
        allowed = {*LOOPBACK_NAMES, self.bind.lower(), *(h.lower() for h in self.hosts)}
        # bound to every interface, the station is also reached by its addresses: an IP
        # literal cannot be rebound to another site as a name can
        return name in allowed or (self.bind in ("0.0.0.0", "::") and _is_ip(name))

    def token_matches(self, presented: str | None, session: str | None) -> bool:
        """Whether a state-changing request carries the page's token for its session, or
        the configured token itself (a script's)."""
        if presented is None:
            return False
        wanted = [self.page_token_for(session), *([self.configured_token]
                                                  if self.configured_token else [])]
        return any(hmac.compare_digest(presented.encode(), w.encode()) for w in wanted)

    def origin_allowed(self, origin: str | None, scheme: str, host_header: str) -> bool:
        """A request without ``Origin`` (not from a browser's page) passes; one with it must
        come from the console's own origin."""
        return origin is None or origin.lower() == f"{scheme}://{host_header}".lower()

    def login(self, presented: str | None) -> str | None:
        """A new session id for the right configured token, else None."""
        if self.configured_token is None or presented is None or not hmac.compare_digest(
                presented.encode(), self.configured_token.encode()):
            return None
        session = secrets.token_urlsafe(32)
        self._sessions.add(session)
        return session

    def logged_in(self, session: str | None) -> bool:
        return not self.needs_login or (session is not None and any(
            hmac.compare_digest(session.encode(), known.encode()) for known in self._sessions))


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True
