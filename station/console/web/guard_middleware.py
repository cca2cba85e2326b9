"""The web console's access rules (:mod:`station.console.web.security`) applied to every
HTTP request before it reaches a route."""

from __future__ import annotations

from starlette.requests import Request
from starlette.responses import JSONResponse, PlainTextResponse, Response
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from station.console.web.security import SESSION_COOKIE, TOKEN_HEADER, Guard

# Every answer: not to be embedded by another site, nor read as another type than it says.
GUARD_HEADERS = [(b"cross-origin-resource-policy", b"same-origin"),
                 (b"x-content-type-options", b"nosniff")]


def json_error(status: int, message: str) -> JSONResponse:
    """The console's error answer: ``{"error": message}`` with ``status``."""
    return JSONResponse({"error": message}, status_code=status)


class GuardMiddleware:
    """Host, login, token and origin rules of :mod:`station.console.web.security`."""

    OPEN_PATHS = ("/login", "/api/login", "/static/")

    def __init__(self, app: ASGIApp, guard: Guard):
        self.app = app
        self.guard = guard

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        request = Request(scope)
        refusal = self._refusal(request)
        if refusal is not None:
            await refusal(scope, receive, send)
            return

        async def send_guarded(message: Message) -> None:
            if message["type"] == "http.response.start":
                message.setdefault("headers", [])
                message["headers"] = [*message["headers"], *GUARD_HEADERS]
            await send(message)

        await self.app(scope, receive, send_guarded)

    def _refusal(self, request: Request) -> Response | None:
        guard = self.guard
        host = request.headers.get("host", "")
        if not guard.host_allowed(host):
            return PlainTextResponse(f"host {host!r} is not this console's", status_code=421)
        if request.headers.get("sec-fetch-site") == "cross-site":
            # another site's page (an <img> or <script> of it) reads nothing here either
            return json_error(403, "cross-site request refused")
        path = request.url.path
        if not any(path == p or path.startswith(p) for p in self.OPEN_PATHS) and \
                not guard.logged_in(request.cookies.get(SESSION_COOKIE)):
            if path.startswith("/api/"):
                return json_error(401, "log in first (POST /api/login with the console's token)")
            return Response(status_code=303, headers={"location": "/login"})
        if request.method not in ("GET", "HEAD"):
            if not guard.origin_allowed(request.headers.get("origin"), request.url.scheme, host):
                return json_error(403, "cross-site request refused")
            if path != "/api/login" and not guard.token_matches(
                    request.headers.get(TOKEN_HEADER), request.cookies.get(SESSION_COOKIE)):
                return json_error(403, f"the {TOKEN_HEADER} header is missing or wrong")
        return None
